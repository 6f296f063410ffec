// linktrack._core: the C++ library for Python. Errors become Python
// exceptions: FileError -> FileNotFoundError, FormatError -> linktrack.Error
// (a ValueError), DeviceError -> linktrack.DeviceError (a RuntimeError).
#include "common.h"

#include <cstdint>
#include <cstdio>
#include <cstring>

namespace py = pybind11;

namespace {

// Messages may quote bytes of a file that are not UTF-8; Python would then
// fail to decode the message itself (UnicodeDecodeError). Invalid bytes are
// written as \xNN instead.
std::string valid_utf8(const char* text) {
  std::string out;
  const auto* s = reinterpret_cast<const unsigned char*>(text);
  const size_t n = std::strlen(text);
  for (size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) ok = (s[i + k] & 0xC0) == 0x80;
    if (ok && len > 1) {
      uint32_t cp = c & (0xFF >> (len + 1));
      for (size_t k = 1; k < len; ++k) cp = (cp << 6) | (s[i + k] & 0x3F);
      const uint32_t min_cp[] = {0, 0, 0x80, 0x800, 0x10000};
      ok = cp >= min_cp[len] && cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF);  // no overlong forms, no surrogates
    }
    if (ok) {
      out.append(text + i, len);
      i += len;
    } else {
      char esc[5];
      std::snprintf(esc, sizeof esc, "\\x%02X", c);
      out += esc;
      ++i;
    }
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "linktrack C++ core";
  static py::exception<linktrack::Error> error(m, "Error", PyExc_ValueError);
  static py::exception<linktrack::DeviceError> device_error(m, "DeviceError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const linktrack::FileError& e) {
      PyErr_SetString(PyExc_FileNotFoundError, valid_utf8(e.what()).c_str());
    } catch (const linktrack::DeviceError& e) {
      PyErr_SetString(device_error.ptr(), valid_utf8(e.what()).c_str());
    } catch (const linktrack::Error& e) {
      PyErr_SetString(error.ptr(), valid_utf8(e.what()).c_str());
    }
  });
  linktrack::py_bind::bind_geometry(m);
  linktrack::py_bind::bind_sequence(m);
  linktrack::py_bind::bind_vk(m);
  linktrack::py_bind::bind_render(m);
  linktrack::py_bind::bind_engine(m);
  linktrack::py_bind::bind_tracker(m);
  linktrack::py_bind::bind_video(m);
  linktrack::py_bind::bind_tracking_parts(m);
}
