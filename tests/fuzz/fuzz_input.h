// What every fuzz harness shares: the parsers read files, so the fuzzer's
// input is written to a file of this process (named so that the parser picks
// its format by the extension) before the parser is called. A linktrack::Error
// is the expected answer to a bad file; any other exception, a crash or a
// sanitizer report is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace linktrack::fuzz {

// The folder of this process's input files, made once, removed at exit.
inline const std::filesystem::path& input_dir() {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(tmp ? tmp : "/tmp") /
                              ("linktrack-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] { std::error_code ec; std::filesystem::remove_all(input_dir(), ec); });
    return d;
  }();
  return dir;
}

// Writes `data` to input_dir()/name and returns its path.
inline std::string write_input(const uint8_t* data, size_t size, const std::string& name) {
  const std::string path = (input_dir() / name).string();
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();  // the harness's own folder: not the parser's problem
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace linktrack::fuzz
