// Fuzzes read_tum, the camera-pose and tracking-output trajectory reader.
#include "fuzz_input.h"
#include "linktrack/error.h"
#include "linktrack/tum.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = linktrack::fuzz::write_input(data, size, "poses.txt");
  try {
    linktrack::read_tum(path, 30.0);
  } catch (const linktrack::Error&) {
  }
  return 0;
}
