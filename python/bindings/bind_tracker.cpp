// The tracker and its configuration for Python.
#include <opencv2/imgproc.hpp>

#include "common.h"
#include "linktrack/tracker.h"

namespace linktrack::py_bind {

namespace {

// (H, W, 3) RGB or (H, W) grey uint8 -> BGR / grey cv::Mat (a copy).
cv::Mat image_from_numpy(const py::handle& obj, const char* what) {
  auto a = py::array_t<uint8_t, py::array::c_style>::ensure(obj);
  py::array arr = py::reinterpret_borrow<py::array>(obj);
  if (!a || py::dtype::of<uint8_t>().not_equal(arr.dtype()))
    throw FormatError(std::string(what) + ": image: expected a uint8 array (H, W, 3) RGB or (H, W) grey");
  if (a.ndim() == 2) return cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC1,
                                    const_cast<uint8_t*>(a.data())).clone();
  if (a.ndim() != 3 || a.shape(2) != 3)
    throw FormatError(std::string(what) + ": image: expected shape (H, W, 3) or (H, W), got " + shape_of(a));
  if (a.size() == 0) return cv::Mat();  // an empty frame: the tracker reports it
  cv::Mat rgb(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC3, const_cast<uint8_t*>(a.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

TrackerConfig config_from_object(const py::object& config) {
  if (config.is_none()) return TrackerConfig{};
  if (py::isinstance<py::str>(config)) {
    std::string s = config.cast<std::string>();
    if (!s.empty() && s.front() == '{') return TrackerConfig::from_json(s, "config");
    return TrackerConfig::from_file(s);
  }
  if (py::isinstance<py::dict>(config)) {
    std::string s = py::module_::import("json").attr("dumps")(config).cast<std::string>();
    return TrackerConfig::from_json(s, "config");
  }
  throw FormatError("Tracker: config must be None, a dict, a JSON string or a file path");
}

std::vector<Pose> poses_from_object(const Arm& arm, const py::object& obj, const char* what) {
  if (py::isinstance<py::dict>(obj)) {
    py::dict d = obj.cast<py::dict>();
    std::vector<Pose> out;
    for (const Link& l : arm.links()) {
      if (!d.contains(l.name)) throw FormatError(std::string(what) + ": no pose for link '" + l.name + "'");
      out.push_back(pose_from_numpy(d[py::str(l.name)], std::string(what) + "[" + l.name + "]"));
    }
    return out;
  }
  return poses_from_numpy(obj, what);
}

py::list contours_to_list(const std::vector<std::vector<ContourSample>>& contours) {
  py::list out;
  for (const auto& c : contours) {
    py::array_t<float> px({static_cast<py::ssize_t>(c.size()), py::ssize_t(2)});
    auto v = px.mutable_unchecked<2>();
    for (size_t i = 0; i < c.size(); ++i) v(i, 0) = c[i].px.x(), v(i, 1) = c[i].px.y();
    out.append(px);
  }
  return out;
}

py::dict step_to_dict(const TrackStep& s) {
  py::dict d;
  d["frame"] = s.frame;
  d["poses"] = poses_to_numpy(s.poses);
  if (s.q.size() > 0) d["joints"] = py::array_t<double>(static_cast<py::ssize_t>(s.q.size()), s.q.data());
  py::list states;
  for (LinkState st : s.states) states.append(to_string(st));
  d["states"] = states;
  d["scores"] = py::array_t<double>(static_cast<py::ssize_t>(s.scores.size()), s.scores.data());
  d["inliers"] = py::array_t<int>(static_cast<py::ssize_t>(s.inliers.size()), s.inliers.data());
  d["contours"] = contours_to_list(s.contours);
  d["frame_ok"] = s.frame_ok;
  d["problem"] = s.problem;
  d["recovered"] = s.recovered;
  py::dict rig;
  rig["ring_angle_deg"] = s.rig.ring_angle_deg;
  rig["pitch_deg"] = s.rig.pitch_deg;
  rig["in_view_fraction"] = s.rig.in_view_fraction;
  d["rig"] = rig;
  py::dict t;
  t["edges_ms"] = s.timings.edges_ms;
  t["predict_ms"] = s.timings.predict_ms;
  t["match_ms"] = s.timings.match_ms;
  t["align_ms"] = s.timings.align_ms;
  t["reacquire_ms"] = s.timings.reacquire_ms;
  t["fill_ms"] = s.timings.fill_ms;
  t["refine_ms"] = s.timings.refine_ms;
  t["total_ms"] = s.timings.total_ms;
  t["engine_upload_ms"] = s.timings.engine.upload_ms;
  t["engine_dispatch_ms"] = s.timings.engine.dispatch_ms;
  t["engine_readback_ms"] = s.timings.engine.readback_ms;
  d["timings"] = t;
  return d;
}

}  // namespace

void bind_tracker(py::module_& m) {
  m.def("default_tracker_config", [] { return TrackerConfig{}.to_json(); },
        "The tracker's default configuration as a JSON string (every key; docs/configuration.md).");
  m.def("tracker_config_keys", [] {
    py::list out;
    for (const ConfigKey& k : TrackerConfig::keys()) {
      py::dict d;
      d["key"] = k.key, d["type"] = k.type, d["default"] = k.default_json, d["unit"] = k.unit,
      d["description"] = k.description;
      out.append(d);
    }
    return out;
  }, "Every key of the tracker's configuration, by group in the order of the stages: dicts of key (dotted path), type, "
     "default (JSON text), unit and description (what docs/configuration.md is generated from).");
  m.def("check_tracker_config", [](py::object config) { return config_from_object(config).to_json(); },
        py::arg("config"), "Validates a configuration (dict, JSON text or path) and returns it complete, as JSON.");

  py::class_<Tracker>(m, "Tracker",
      "The online loop: Tracker(arm, camera, config=None); reset(initial_poses); step(image, T_world_camera).\n"
      "config: None (defaults), a dict, a JSON string or the path of a JSON file (missing keys keep their defaults).")
      .def(py::init([](const Arm& arm, const Camera& camera, py::object config) {
             TrackerConfig c = config_from_object(config);
             py::gil_scoped_release release;
             return std::make_unique<Tracker>(arm, camera, c);
           }),
           py::arg("arm"), py::arg("camera"), py::arg("config") = py::none())
      .def_property_readonly("device_name", &Tracker::device_name)
      .def_property_readonly("camera", &Tracker::camera)
      .def_property_readonly("arm", &Tracker::arm, py::return_value_policy::reference_internal)
      .def_property_readonly("config", [](const Tracker& t) { return t.config().to_json(); })
      .def_property_readonly("poses", [](const Tracker& t) { return poses_to_numpy(t.poses()); })
      .def_property_readonly("joint_names", &Tracker::joint_names,
                             "The moving joints of a URDF arm, in the order of step()['joints'] (empty for a cone-model arm).")
      .def("reset", [](Tracker& t, py::object poses, int frame, double fps) {
        t.reset(poses_from_object(t.arm(), poses, "Tracker.reset: initial_poses"), frame, fps);
      }, py::arg("initial_poses"), py::arg("frame") = 0, py::arg("fps") = 30.0,
         "initial_poses: dict link name -> (4, 4) T_world_link, or (n_links, 4, 4).")
      .def("step", [](Tracker& t, py::object image, py::object T_world_camera) {
        cv::Mat im = image_from_numpy(image, "Tracker.step");
        Pose T = pose_from_numpy(T_world_camera, "Tracker.step: T_world_camera");
        TrackStep s;
        {
          py::gil_scoped_release release;
          s = t.step(im, T);
        }
        return step_to_dict(s);
      }, py::arg("image"), py::arg("T_world_camera"),
         "image: (H, W, 3) uint8 RGB or (H, W) grey; T_world_camera: (4, 4). Returns dict: poses (n, 4, 4) "
         "T_world_link, states (list of 'tracked'/'filled'/'lost'), scores (n,) px, inliers (n,), contours "
         "(list of (k, 2) pixels at the final poses), frame_ok, problem, recovered, rig, timings (ms).");
}

}  // namespace linktrack::py_bind
