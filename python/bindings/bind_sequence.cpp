// Sequences, TUM trajectories and tracking output for Python.
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "common.h"
#include "linktrack/sequence.h"
#include "linktrack/tum.h"

namespace linktrack::py_bind {

namespace {

py::dict link_dict(const Arm& arm, const std::vector<Pose>& poses) {
  py::dict d;
  for (int l = 0; l < arm.num_links(); ++l) d[py::str(arm.links()[l].name)] = pose_to_numpy(poses[l]);
  return d;
}

// BGR or grey cv::Mat -> (H, W, 3) uint8 RGB array (a copy).
py::array_t<uint8_t> to_rgb_array(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  py::array_t<uint8_t> a({rgb.rows, rgb.cols, 3});
  for (int r = 0; r < rgb.rows; ++r)
    std::memcpy(a.mutable_data(r, 0, 0), rgb.ptr(r), static_cast<size_t>(rgb.cols) * 3);
  return a;
}

}  // namespace

void bind_sequence(py::module_& m) {
  py::class_<Sequence>(m, "Sequence", "A sequence in the shared format (linkseq/1).")
      .def_static("open", &Sequence::open, py::arg("path"), "The sequence folder or its sequence.json.")
      .def_property_readonly("dir", &Sequence::dir)
      .def_property_readonly("arm", &Sequence::arm, py::return_value_policy::reference_internal)
      .def_property_readonly("camera", &Sequence::camera)
      .def_property_readonly("frames", &Sequence::frames)
      .def_property_readonly("fps", &Sequence::fps)
      .def_property_readonly("camera_poses", [](const Sequence& s) { return poses_to_numpy(s.camera_poses()); },
                             "(frames, 4, 4) T_world_camera")
      .def_property_readonly("initial_poses", [](const Sequence& s) { return link_dict(s.arm(), s.initial_poses()); },
                             "dict link name -> (4, 4) T_world_link at frame 0")
      .def_property_readonly("ground_truth", [](const Sequence& s) -> py::object {
        if (!s.has_ground_truth()) return py::none();
        py::dict d;
        for (int l = 0; l < s.arm().num_links(); ++l)
          d[py::str(s.arm().links()[l].name)] = poses_to_numpy(s.ground_truth()[l]);
        return d;
      }, "dict link name -> (frames, 4, 4) T_world_link, or None")
      .def_property_readonly("ground_truth_joints", [](const Sequence& s) -> py::object {
        if (s.ground_truth_joints().empty()) return py::none();
        return py::str(s.ground_truth_joints());
      }, "The CSV of true joint positions, or None.")
      .def("image_path", &Sequence::image_path, py::arg("frame"))
      .def("image", [](const Sequence& s, int frame) {
        cv::Mat im;
        {
          py::gil_scoped_release release;
          im = s.image(frame);
        }
        return to_rgb_array(im);
      }, py::arg("frame"), "(H, W, 3) uint8 RGB image of a frame")
      .def("__len__", &Sequence::frames)
      .def("__repr__", [](const Sequence& s) {
        return "<linktrack.Sequence " + s.dir() + ": " + std::to_string(s.frames()) + " frames, " +
               std::to_string(s.arm().num_links()) + " links>";
      });

  m.def("read_tum", [](const std::string& path, double fps) {
    py::dict d;
    for (const auto& [f, T] : read_tum(path, fps)) d[py::int_(f)] = pose_to_numpy(T);
    return d;
  }, py::arg("path"), py::arg("fps"), "TUM file -> dict frame -> (4, 4) pose");

  m.def("write_tum", [](const std::string& path, std::vector<int> frames, py::object poses, double fps,
                        const std::string& comment) {
    std::vector<Pose> p = poses_from_numpy(poses, "write_tum: poses");
    write_tum(path, frames, p, fps, comment);
  }, py::arg("path"), py::arg("frames"), py::arg("poses"), py::arg("fps"), py::arg("comment") = "");

  // One row of a TUM file, as write_tum writes it, for writers that add a row per frame.
  m.def("tum_row", [](int frame, py::object pose, double fps) {
    const auto v = pose_to_tum(pose_from_numpy(pose, "tum_row: pose"));
    char buf[256];
    std::snprintf(buf, sizeof buf, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", frame / fps, v[0], v[1], v[2], v[3],
                  v[4], v[5], v[6]);
    return std::string(buf);
  }, py::arg("frame"), py::arg("pose"), py::arg("fps"), "'timestamp tx ty tz qx qy qz qw\\n' of a (4, 4) pose");

  m.def("read_tracking_output", [](const std::string& dir, double fps, const std::vector<std::string>& links) {
    TrackingResult r = read_tracking_output(dir, fps, links);
    py::dict poses;
    for (const auto& [link, m2] : r.poses) {
      py::dict d;
      for (const auto& [f, T] : m2) d[py::int_(f)] = pose_to_numpy(T);
      poses[py::str(link)] = d;
    }
    py::list status;
    for (const StatusRow& s : r.status)
      status.append(py::make_tuple(s.frame, s.link, to_string(s.state), s.score, s.inliers));
    py::dict out;
    out["poses"] = poses;
    out["status"] = status;
    return out;
  }, py::arg("dir"), py::arg("fps"), py::arg("links") = std::vector<std::string>{},
     "Tracking output folder -> {'poses': {link: {frame: 4x4}}, 'status': [(frame, link, state, score, inliers)]}; "
     "links: read only these links' files (default: every .txt).");
}

}  // namespace linktrack::py_bind
