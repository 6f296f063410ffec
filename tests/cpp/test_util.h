// Helpers shared by the C++ tests: scratch folders, small files, and a check
// that a call throws a given exception type whose message holds given text.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace linktrack::test {

// A fresh folder under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  std::string path(const std::string& name = "") const;

 private:
  std::filesystem::path dir_;
};

void write_text(const std::string& path, const std::string& text);
void write_bytes(const std::string& path, const std::string& bytes);

// A unit cube [0,1]^3 (8 vertices, 12 outward triangles), optionally offset.
std::vector<Eigen::Vector3f> cube_corners(float size = 1.f, Eigen::Vector3f offset = Eigen::Vector3f::Zero());
std::string binary_stl(const std::vector<Eigen::Vector3f>& corners);
std::string ascii_stl(const std::vector<Eigen::Vector3f>& corners);

// The shared folder beside the checkout, or "" when it is absent.
std::string shared_dir();

// Random seed for this run (printed once); LINKTRACK_TEST_SEED repeats a run.
unsigned test_seed();

}  // namespace linktrack::test

// EXPECT_THROW_MSG(statement, ExceptionType, "text in the message")
#define EXPECT_THROW_MSG(stmt, type, text)                                              \
  do {                                                                                  \
    try {                                                                               \
      stmt;                                                                             \
      ADD_FAILURE() << "expected " #type " containing \"" << (text) << "\"";           \
    } catch (const type& e) {                                                           \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos)                    \
          << "message was: " << e.what();                                               \
    }                                                                                   \
  } while (0)
