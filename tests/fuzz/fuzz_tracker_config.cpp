// Fuzzes TrackerConfig::from_json, the tracker configuration (--config), and
// checks that a configuration it accepts survives its own round trip.
#include <cstdlib>
#include <string>

#include "linktrack/error.h"
#include "linktrack/tracker.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  linktrack::TrackerConfig c;
  try {
    c = linktrack::TrackerConfig::from_json(text, "fuzz");
  } catch (const linktrack::Error&) {
    return 0;
  }
  // Accepted: its own JSON must load back to the same (an exception here is a finding too).
  const std::string again = c.to_json();
  if (linktrack::TrackerConfig::from_json(again, "round trip").to_json() != again) std::abort();
  return 0;
}
