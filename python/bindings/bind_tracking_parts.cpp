// The tracker's parts for Python: image edges (step 11), topology filling
// (step 14) and cooperative refinement (step 15). Thin: NumPy in and out,
// shapes and dtypes checked with messages that say what was expected, the
// GIL released around the work.
#include <opencv2/imgproc.hpp>

#include "common.h"
#include "linktrack/edge_reference.h"
#include "linktrack/edges.h"
#include "linktrack/refine.h"
#include "linktrack/topology.h"

namespace linktrack::py_bind {

namespace {

using U8 = py::array_t<uint8_t, py::array::c_style>;
using F32 = py::array_t<float, py::array::c_style | py::array::forcecast>;
using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;

py::array_t<uint8_t> u8_to_numpy(const cv::Mat& m) {
  py::array_t<uint8_t> a({static_cast<py::ssize_t>(m.rows), static_cast<py::ssize_t>(m.cols)});
  for (int y = 0; y < m.rows; ++y) std::memcpy(a.mutable_data(y, 0), m.ptr<uint8_t>(y), m.cols);
  return a;
}

// CV_32F -> (H, W), CV_32FC2 -> (H, W, 2).
py::array_t<float> f32_to_numpy(const cv::Mat& m) {
  std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(m.rows), static_cast<py::ssize_t>(m.cols)};
  if (m.channels() > 1) shape.push_back(m.channels());
  py::array_t<float> a(shape);
  const size_t row = static_cast<size_t>(m.cols) * m.channels() * sizeof(float);
  for (int y = 0; y < m.rows; ++y) std::memcpy(reinterpret_cast<char*>(a.mutable_data()) + y * row, m.ptr<float>(y), row);
  return a;
}

// (n,) booleans (bool or integer arrays, or a list).
std::vector<bool> bools_from_numpy(const py::handle& obj, int n, const std::string& what) {
  auto a = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 1 || a.shape(0) != n)
    throw FormatError(what + ": expected a bool array of shape (" + std::to_string(n) + ",), got shape " +
                      (a ? shape_of(a) : std::string("?")));
  std::vector<bool> out(n);
  for (int i = 0; i < n; ++i) out[i] = a.data()[i];
  return out;
}

// (n, 4, 4) poses; only the entries with `check[i]` are validated (the
// others are not read by the C++ side and may hold anything, even NaN).
std::vector<Pose> poses_for(const py::handle& obj, int n, const std::vector<bool>& check, const std::string& what) {
  F64 a = F64::ensure(obj);
  if (!a || a.ndim() != 3 || a.shape(0) != n || a.shape(1) != 4 || a.shape(2) != 4)
    throw FormatError(what + ": expected an array of shape (" + std::to_string(n) + ", 4, 4), got shape " +
                      (a ? shape_of(a) : std::string("?")));
  auto v = a.unchecked<3>();
  std::vector<Pose> out(n, Pose::Identity());
  for (int i = 0; i < n; ++i) {
    if (!check[i]) continue;
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = v(i, r, c);
    out[i] = pose_from_matrix(M, what + "[" + std::to_string(i) + "]");
  }
  return out;
}

py::array_t<double> doubles_to_numpy(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

}  // namespace

void bind_tracking_parts(py::module_& m) {
  py::class_<EdgeExtractor>(m, "EdgeExtractor",
      "Image edges (step 11): undistorted grey image, Canny edges grouped into 8-connected chains (chains "
      "shorter than min_segment_px dropped) and their distance image, clamped at max_distance_px.\n\n"
      "Parameters: blur_sigma, canny_low, canny_high (on the L2 Sobel magnitude of the 8-bit grey image), "
      "min_segment_px, max_distance_px, min_contrast (grey-level span below which an image is blank), "
      "colour (Canny on the strongest channel's gradient of colour images), directions (the nearest edge's "
      "tangent at every pixel, for oriented matching).")
      .def(py::init([](const Camera& camera, double blur_sigma, double canny_low, double canny_high,
                       int min_segment_px, double max_distance_px, double min_contrast, bool colour,
                       bool directions) {
             EdgeParams p;
             p.blur_sigma = blur_sigma, p.canny_low = canny_low, p.canny_high = canny_high;
             p.min_segment_px = min_segment_px, p.max_distance_px = max_distance_px, p.min_contrast = min_contrast;
             p.colour = colour;
             p.directions = directions;
             return std::make_unique<EdgeExtractor>(camera, p);
           }),
           py::arg("camera"), py::arg("blur_sigma") = 1.0, py::arg("canny_low") = 30.0, py::arg("canny_high") = 90.0,
           py::arg("min_segment_px") = 15, py::arg("max_distance_px") = 50.0, py::arg("min_contrast") = 5.0,
           py::arg("colour") = true, py::arg("directions") = false)
      .def_property_readonly("pinhole", &EdgeExtractor::pinhole,
                             "the camera the outputs obey (the input camera without distortion)")
      .def_property_readonly("camera", &EdgeExtractor::camera)
      .def("process", [](const EdgeExtractor& ex, py::array image, py::object roi) {
        if (!py::dtype::of<uint8_t>().is(image.dtype()))
          throw FormatError("EdgeExtractor.process: image: expected uint8, got " +
                            std::string(py::str(image.dtype())));
        const bool colour = image.ndim() == 3 && image.shape(2) == 3;
        if (!(image.ndim() == 2 || colour))
          throw FormatError("EdgeExtractor.process: image: expected shape (H, W, 3) RGB or (H, W), got " +
                            shape_of(image));
        cv::Rect region;
        if (!roi.is_none()) {
          const auto r = roi.cast<std::vector<int>>();
          if (r.size() != 4 || r[2] < 0 || r[3] < 0)
            throw FormatError("EdgeExtractor.process: roi: expected (x, y, width, height) with width, height >= 0");
          region = cv::Rect(r[0], r[1], r[2], r[3]);
        }
        U8 a = U8::ensure(image);  // C-contiguous (a copy only when the input was not)
        cv::Mat view(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), colour ? CV_8UC3 : CV_8UC1,
                     const_cast<uint8_t*>(a.data()));
        EdgeResult r;
        {
          py::gil_scoped_release release;
          cv::Mat bgr;
          if (colour) cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);  // NumPy images are RGB, the core's BGR
          r = ex.process(colour ? bgr : view, region);
        }
        py::dict t;
        t["undistort_ms"] = r.undistort_ms;
        t["edges_ms"] = r.edges_ms;
        t["group_ms"] = r.group_ms;
        t["directions_ms"] = r.directions_ms;
        t["distance_ms"] = r.distance_ms;
        t["total_ms"] = r.total_ms;
        py::dict d;
        d["edges"] = u8_to_numpy(r.edges);
        d["distance"] = f32_to_numpy(r.distance);
        if (!r.direction.empty()) d["direction"] = f32_to_numpy(r.direction);
        d["grey"] = u8_to_numpy(r.grey);
        d["ok"] = r.ok;
        d["problem"] = r.problem;
        d["edge_pixels"] = r.edge_pixels;
        d["segments"] = r.segments;
        d["dropped_segments"] = r.dropped_segments;
        d["timings"] = t;
        return d;
      }, py::arg("image"), py::arg("roi") = py::none(),
         "image: uint8 (H, W, 3) RGB or (H, W) grey of the camera's size; roi: optional (x, y, width, height), "
         "the only part searched for edges (outside it: none).\n"
         "Returns dict: edges (H, W) uint8 (255 on kept edges), distance (H, W) float32 pixels, grey (H, W) uint8 "
         "undistorted, direction (H, W, 2) float32 unit tangent of the nearest edge ((0, 0): none; absent when "
         "directions=False), ok (False for an empty, blank or wrongly sized image: then distance is all max_distance_px), "
         "problem (str), edge_pixels, segments, dropped_segments, timings (dict, ms).");

  m.def("opencv_edge_reference", [](py::array image, double canny_low, double canny_high) {
        if (!py::dtype::of<uint8_t>().is(image.dtype()))
          throw FormatError("opencv_edge_reference: image: expected uint8, got " + std::string(py::str(image.dtype())));
        const bool colour = image.ndim() == 3 && image.shape(2) == 3;
        if (!(image.ndim() == 2 || colour))
          throw FormatError("opencv_edge_reference: image: expected shape (H, W, 3) BGR or (H, W), got " +
                            shape_of(image));
        U8 a = U8::ensure(image);
        const cv::Mat view(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), colour ? CV_8UC3 : CV_8UC1,
                           const_cast<uint8_t*>(a.data()));
        EdgeReferenceTimings t;
        {
          py::gil_scoped_release release;
          t = opencv_edge_reference(view, canny_low, canny_high);
        }
        py::dict d;
        d["grey_ms"] = t.grey_ms;
        d["canny_ms"] = t.canny_ms;
        d["distance_ms"] = t.distance_ms;
        d["total_ms"] = t.total_ms;
        d["edge_pixels"] = t.edge_pixels;
        return d;
      }, py::arg("image"), py::arg("canny_low") = 30.0, py::arg("canny_high") = 90.0,
      "OpenCV's grey Canny (3x3 Sobel, L2) and exact distance transform (DIST_L2, precise) of one frame, timed: "
      "the yardstick of `linktrack bench edges`. image: uint8 (H, W, 3) BGR (channel order does not matter "
      "for the time) or (H, W) grey. Returns grey_ms, canny_ms, distance_ms, total_ms and Canny's edge_pixels.");

  m.def("fill_topology", [](const Arm& arm, py::object known, py::object predicted, py::object poses,
                            int iterations, double tolerance_m) {
    const int n = arm.num_links();
    const std::vector<bool> k = bools_from_numpy(known, n, "fill_topology: known");
    std::vector<Pose> pred = poses_for(predicted, n, std::vector<bool>(n, true), "fill_topology: predicted");
    std::vector<Pose> T = poses_for(poses, n, k, "fill_topology: poses");
    FillParams p;
    p.iterations = iterations, p.tolerance_m = tolerance_m;
    {
      py::gil_scoped_release release;
      fill_topology(arm, k, pred, T, p);
    }
    return poses_to_numpy(T);
  }, py::arg("arm"), py::arg("known"), py::arg("predicted"), py::arg("poses"), py::arg("iterations") = 20,
     py::arg("tolerance_m") = 1e-5,
     "Poses (n, 4, 4) T_world_link for every link: known links (known: (n,) bool) keep poses[i]; the others are "
     "filled from their neighbours, the joints and their limits, and predicted (n, 4, 4) (their entries of "
     "poses are not read).");

  m.def("joint_gaps", [](const Arm& arm, py::object poses) {
    return doubles_to_numpy(joint_gaps(arm, poses_for(poses, arm.num_links(), std::vector<bool>(arm.num_links(), true),
                                                      "joint_gaps: poses")));
  }, py::arg("arm"), py::arg("poses"), "Per joint: |distal_parent - proximal_child| in metres, (n_joints,) float64.");
  m.def("joint_bends_deg", [](const Arm& arm, py::object poses) {
    return doubles_to_numpy(joint_bends_deg(
        arm, poses_for(poses, arm.num_links(), std::vector<bool>(arm.num_links(), true), "joint_bends_deg: poses")));
  }, py::arg("arm"), py::arg("poses"), "Per joint: angle between parent and child axes, degrees, (n_joints,) float64.");

  m.def("refine_arm", [](const Arm& arm, const Camera& camera, py::object T_world_cam, py::object distance,
                         py::object tracked, py::object model_points, py::object poses, double alpha, double beta,
                         double gamma, double inlier_px, bool joint_limits, int max_evaluations,
                         double time_budget_ms, double length_unit_m, int max_points) {
    const int n = arm.num_links();
    const Pose T_wc = pose_from_numpy(T_world_cam, "refine_arm: T_world_cam");
    const std::vector<bool> tr = bools_from_numpy(tracked, n, "refine_arm: tracked");
    std::vector<Pose> T = poses_for(poses, n, std::vector<bool>(n, true), "refine_arm: poses");
    std::vector<RefineLinkInput> in(n);
    py::list pts = model_points.is_none() ? py::list() : py::list(model_points);
    if (!model_points.is_none() && static_cast<int>(pts.size()) != n)
      throw FormatError("refine_arm: model_points: expected a list of " + std::to_string(n) +
                        " arrays (k, 3), got " + std::to_string(pts.size()));
    for (int i = 0; i < n; ++i) {
      in[i].tracked = tr[i];
      if (model_points.is_none() || pts[i].is_none()) continue;
      F32 a = F32::ensure(pts[i]);
      if (!a || a.ndim() != 2 || a.shape(1) != 3)
        throw FormatError("refine_arm: model_points[" + std::to_string(i) + "]: expected shape (k, 3), got " +
                          (a ? shape_of(a) : std::string("?")));
      auto v = a.unchecked<2>();
      for (py::ssize_t k = 0; k < a.shape(0); ++k) in[i].model_points.emplace_back(v(k, 0), v(k, 1), v(k, 2));
    }
    cv::Mat dist;
    if (!distance.is_none()) {
      py::array arr = py::reinterpret_borrow<py::array>(distance);
      if (!py::isinstance<py::array>(distance) || !py::dtype::of<float>().is(arr.dtype()) || arr.ndim() != 2)
        throw FormatError("refine_arm: distance: expected a float32 array (H, W)");
      auto a = py::array_t<float, py::array::c_style>::ensure(distance);
      dist = cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_32F,
                     const_cast<float*>(a.data())).clone();
    }
    RefineParams p;
    p.alpha = alpha, p.beta = beta, p.gamma = gamma, p.inlier_px = inlier_px, p.joint_limits = joint_limits;
    p.max_evaluations = max_evaluations, p.time_budget_ms = time_budget_ms, p.length_unit_m = length_unit_m;
    p.max_points = max_points;
    RefineResult r;
    {
      py::gil_scoped_release release;
      r = refine_arm(arm, camera, T_wc, dist, in, T, p);
    }
    py::dict d;
    d["cost_before"] = r.cost_before;
    d["cost_after"] = r.cost_after;
    d["evaluations"] = r.evaluations;
    d["ms"] = r.ms;
    d["gaps_before"] = doubles_to_numpy(r.gaps_before);
    d["gaps_after"] = doubles_to_numpy(r.gaps_after);
    d["image_before"] = doubles_to_numpy(r.image_before);
    d["image_after"] = doubles_to_numpy(r.image_after);
    d["max_bend_excess_deg"] = r.max_bend_excess_deg;
    d["kept_estimate"] = r.kept_estimate;
    d["stop"] = r.stop;
    return py::make_tuple(poses_to_numpy(T), d);
  }, py::arg("arm"), py::arg("camera"), py::arg("T_world_cam"), py::arg("distance"), py::arg("tracked"),
     py::arg("model_points"), py::arg("poses"), py::arg("alpha") = 1.0, py::arg("beta") = 0.05,
     py::arg("gamma") = 1.0, py::arg("inlier_px") = 8.0, py::arg("joint_limits") = true,
     py::arg("max_evaluations") = 200, py::arg("time_budget_ms") = 3.0, py::arg("length_unit_m") = 1e-3,
     py::arg("max_points") = 150,
     "Cooperative refinement of all link poses (step 15). camera: the pinhole camera the distance image obeys "
     "(EdgeExtractor.pinhole); distance: float32 (H, W) or None when no link is tracked; tracked: (n,) bool; "
     "model_points: list of n float32 (k, 3) link-frame points (None for a link without); poses: (n, 4, 4).\n"
     "Returns (poses (n, 4, 4), dict: cost_before, cost_after, evaluations, ms, gaps_before, gaps_after, "
     "image_before, image_after, max_bend_excess_deg, kept_estimate, stop).");
}

}  // namespace linktrack::py_bind
