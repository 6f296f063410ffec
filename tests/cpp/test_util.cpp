#include "test_util.h"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

namespace linktrack::test {

namespace fs = std::filesystem;

TempDir::TempDir() {
  static std::mt19937_64 rng(std::random_device{}());
  dir_ = fs::temp_directory_path() / ("linktrack-test-" + std::to_string(rng()));
  fs::create_directories(dir_);
}
TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}
std::string TempDir::path(const std::string& name) const { return (dir_ / name).string(); }

void write_text(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}
void write_bytes(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::vector<Eigen::Vector3f> cube_corners(float s, Eigen::Vector3f o) {
  const Eigen::Vector3f v[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  // Counter-clockwise seen from outside.
  const int f[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  std::vector<Eigen::Vector3f> out;
  for (auto& t : f)
    for (int k : t) out.push_back(v[k] * s + o);
  return out;
}

std::string binary_stl(const std::vector<Eigen::Vector3f>& c) {
  std::string s(80, '\0');
  uint32_t n = static_cast<uint32_t>(c.size() / 3);
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (uint32_t i = 0; i < n; ++i) {
    float rec[12] = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j) rec[3 + 3 * k + j] = c[3 * i + k][j];
    s.append(reinterpret_cast<const char*>(rec), 48);
    s.append(2, '\0');
  }
  return s;
}

std::string ascii_stl(const std::vector<Eigen::Vector3f>& c) {
  std::ostringstream s;
  s << "solid test\n";
  for (size_t i = 0; i < c.size(); i += 3) {
    s << " facet normal 0 0 0\n  outer loop\n";
    for (int k = 0; k < 3; ++k) s << "   vertex " << c[i + k].x() << " " << c[i + k].y() << " " << c[i + k].z() << "\n";
    s << "  endloop\n endfacet\n";
  }
  s << "endsolid test\n";
  return s.str();
}

std::string shared_dir() {
  const char* env = std::getenv("LINKTRACK_SHARED");
  std::string d = env ? env : LINKTRACK_SHARED_DIR;
  return fs::is_directory(d) ? d : "";
}

unsigned test_seed() {
  static unsigned seed = [] {
    const char* env = std::getenv("LINKTRACK_TEST_SEED");
    unsigned s = env ? static_cast<unsigned>(std::strtoul(env, nullptr, 10)) : std::random_device{}();
    std::cout << "[ seed     ] LINKTRACK_TEST_SEED=" << s << std::endl;
    return s;
  }();
  return seed;
}

}  // namespace linktrack::test
