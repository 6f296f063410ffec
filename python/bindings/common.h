// Helpers shared by the bind_*.cpp files: pose <-> NumPy conversion and
// shape checks with messages that say what was expected.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "linktrack/error.h"
#include "linktrack/pose.h"

namespace linktrack::py_bind {

namespace py = pybind11;

using Array4 = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline py::array_t<double> pose_to_numpy(const Pose& T) {
  py::array_t<double> a({4, 4});
  auto m = a.mutable_unchecked<2>();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = T.matrix()(r, c);
  return a;
}

inline py::array_t<double> poses_to_numpy(const std::vector<Pose>& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t(4), py::ssize_t(4)});
  auto m = a.mutable_unchecked<3>();
  for (size_t i = 0; i < v.size(); ++i)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(i, r, c) = v[i].matrix()(r, c);
  return a;
}

inline std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// A 4x4 array to a pose; ValueError naming `what` otherwise.
inline Pose pose_from_numpy(const py::handle& obj, const std::string& what) {
  Array4 a = Array4::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw FormatError(what + ": expected a 4x4 array, got shape " + (a ? shape_of(a) : std::string("?")));
  Eigen::Matrix4d M;
  auto v = a.unchecked<2>();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = v(r, c);
  return pose_from_matrix(M, what);
}

// An (n, 4, 4) array to poses.
inline std::vector<Pose> poses_from_numpy(const py::handle& obj, const std::string& what) {
  Array4 a = Array4::ensure(obj);
  if (!a || a.ndim() != 3 || a.shape(1) != 4 || a.shape(2) != 4)
    throw FormatError(what + ": expected an (n, 4, 4) array, got shape " + (a ? shape_of(a) : std::string("?")));
  std::vector<Pose> out;
  auto v = a.unchecked<3>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = v(i, r, c);
    out.push_back(pose_from_matrix(M, what + "[" + std::to_string(i) + "]"));
  }
  return out;
}

void bind_geometry(py::module_& m);
void bind_sequence(py::module_& m);
void bind_vk(py::module_& m);
void bind_render(py::module_& m);
void bind_engine(py::module_& m);
void bind_tracker(py::module_& m);
void bind_video(py::module_& m);
void bind_tracking_parts(py::module_& m);

}  // namespace linktrack::py_bind
