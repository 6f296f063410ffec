// Fuzzes Camera::from_file on one format, chosen at build time by
// LINKTRACK_FUZZ_EXT: json (a sequence.json's camera or a bare one), yaml
// (OpenCV FileStorage or ROS camera_info) or xml (OpenCV FileStorage).
#include "fuzz_input.h"
#include "linktrack/camera.h"
#include "linktrack/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = linktrack::fuzz::write_input(data, size, "camera." LINKTRACK_FUZZ_EXT);
  try {
    linktrack::Camera::from_file(path);
  } catch (const linktrack::Error&) {
  }
  return 0;
}
