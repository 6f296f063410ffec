// Errors raised on bad user input. Every message names the file, the line or
// field, and what is wrong; the Python bindings turn FileError into
// FileNotFoundError and the others into linktrack.Error (a ValueError).
#pragma once

#include <stdexcept>
#include <string>

namespace linktrack {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A file that is missing or cannot be read.
class FileError : public Error {
 public:
  using Error::Error;
};

// A file or value whose content is wrong (format, field, number, size).
class FormatError : public Error {
 public:
  using Error::Error;
};

// A Vulkan problem: no device, no driver, an API call that failed.
class DeviceError : public Error {
 public:
  using Error::Error;
};

}  // namespace linktrack
