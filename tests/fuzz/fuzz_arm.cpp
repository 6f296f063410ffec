// Fuzzes Arm::load on arm.json (LINKTRACK_FUZZ_EXT "json") or a URDF robot
// ("urdf"): the input sits beside a small valid mesh (link.stl) that the links
// may name, so that the fuzzer reaches the joints and links past the mesh
// loading.
#include <cstring>
#include <fstream>

#include "fuzz_input.h"
#include "linktrack/arm.h"
#include "linktrack/error.h"

namespace {

// A binary STL of one tetrahedron: 80-byte header, count, 4 facets.
void write_tetrahedron(const std::string& path) {
  const float v[4][3] = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}, {0, 0, 0.1f}};
  const int faces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  std::ofstream f(path, std::ios::binary);
  char header[80] = {};
  f.write(header, 80);
  const uint32_t n = 4;
  f.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& face : faces) {
    const float normal[3] = {0, 0, 0};
    f.write(reinterpret_cast<const char*>(normal), 12);
    for (int k : face) f.write(reinterpret_cast<const char*>(v[k]), 12);
    const uint16_t attr = 0;
    f.write(reinterpret_cast<const char*>(&attr), 2);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool mesh_written = [] {
    write_tetrahedron((linktrack::fuzz::input_dir() / "link.stl").string());
    return true;
  }();
  (void)mesh_written;
  const std::string path = linktrack::fuzz::write_input(data, size, "arm." LINKTRACK_FUZZ_EXT);
  try {
    linktrack::Arm::load(path);
  } catch (const linktrack::Error&) {
  }
  return 0;
}
