// Fuzzes Mesh::load on one format, chosen at build time by LINKTRACK_FUZZ_EXT
// (stl: binary and ASCII, obj, gltf, glb): every input is either a mesh or a
// linktrack::Error.
#include "fuzz_input.h"
#include "linktrack/error.h"
#include "linktrack/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = linktrack::fuzz::write_input(data, size, "input." LINKTRACK_FUZZ_EXT);
  try {
    linktrack::Mesh::load(path);
  } catch (const linktrack::Error&) {
  }
  return 0;
}
