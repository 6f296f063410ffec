// linktrack._core: the C++ library for Python. Errors become Python
// exceptions: FileError -> FileNotFoundError, FormatError -> linktrack.Error
// (a ValueError), DeviceError -> linktrack.DeviceError (a RuntimeError).
#include "common.h"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "linktrack C++ core";
  static py::exception<linktrack::Error> error(m, "Error", PyExc_ValueError);
  static py::exception<linktrack::DeviceError> device_error(m, "DeviceError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const linktrack::FileError& e) {
      PyErr_SetString(PyExc_FileNotFoundError, e.what());
    } catch (const linktrack::DeviceError& e) {
      PyErr_SetString(device_error.ptr(), e.what());
    } catch (const linktrack::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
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
