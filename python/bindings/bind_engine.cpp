// The template engine and the viewpoint grid for Python.
#include "common.h"
#include "linktrack/chain_align.h"
#include "linktrack/template_engine.h"
#include "linktrack/viewpoints.h"

namespace linktrack::py_bind {

namespace {

using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;
using F32 = py::array_t<float, py::array::c_style | py::array::forcecast>;

// (n_links, N, 4, 4) -> [link][h] poses.
std::vector<std::vector<Pose>> hypotheses_from_numpy(const py::handle& obj, int n_links, const char* what) {
  F64 a = F64::ensure(obj);
  if (!a || a.ndim() != 4 || a.shape(2) != 4 || a.shape(3) != 4)
    throw FormatError(std::string(what) + ": hypotheses: expected a float64 array (n_links, N, 4, 4), got shape " +
                      (a ? shape_of(a) : std::string("?")));
  if (a.shape(0) != n_links)
    throw FormatError(std::string(what) + ": hypotheses: " + std::to_string(a.shape(0)) +
                      " links given, the arm has " + std::to_string(n_links));
  if (a.shape(1) == 0) throw FormatError(std::string(what) + ": hypotheses: the list is empty (N = 0)");
  std::vector<std::vector<Pose>> out(n_links);
  auto v = a.unchecked<4>();
  for (py::ssize_t l = 0; l < a.shape(0); ++l)
    for (py::ssize_t h = 0; h < a.shape(1); ++h) {
      Pose T = Pose::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) T.linear()(r, c) = v(l, h, r, c);
        T.translation()[r] = v(l, h, r, 3);
      }
      out[l].push_back(T);
    }
  return out;
}

cv::Mat distance_from_numpy(const py::handle& obj, const Camera& cam, const std::string& what) {
  auto a = py::array_t<float, py::array::c_style>::ensure(obj);
  py::array arr = py::reinterpret_borrow<py::array>(obj);
  if (!a || py::dtype::of<float>().not_equal(arr.dtype()))
    throw FormatError(what + ": distance_image: expected a float32 array");
  if (a.ndim() != 2 || a.shape(0) != cam.height() || a.shape(1) != cam.width())
    throw FormatError(what + ": distance_image: expected shape (" + std::to_string(cam.height()) +
                      ", " + std::to_string(cam.width()) + "), got " + shape_of(a));
  return cv::Mat(cam.height(), cam.width(), CV_32F, const_cast<float*>(a.data())).clone();
}

// (H, W, 2) float32 unit tangents, as EdgeExtractor.process gives them.
cv::Mat direction_from_numpy(const py::handle& obj, const cv::Mat& dist, const std::string& what) {
  auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 3 || a.shape(0) != dist.rows || a.shape(1) != dist.cols || a.shape(2) != 2)
    throw FormatError(what + ": direction: expected float32 (" + std::to_string(dist.rows) + ", " +
                      std::to_string(dist.cols) + ", 2), got shape " + (a ? shape_of(a) : "?"));
  return cv::Mat(dist.rows, dist.cols, CV_32FC2, const_cast<float*>(a.data())).clone();
}

// (H, W) uint8, non-zero on edge pixels.
cv::Mat edges_from_numpy(const py::handle& obj, const cv::Mat& dist, const std::string& what) {
  auto a = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != dist.rows || a.shape(1) != dist.cols)
    throw FormatError(what + ": edges: expected uint8 (" + std::to_string(dist.rows) + ", " +
                      std::to_string(dist.cols) + "), got shape " + (a ? shape_of(a) : "?"));
  return cv::Mat(dist.rows, dist.cols, CV_8U, const_cast<uint8_t*>(a.data())).clone();
}

OcclusionImage occlusion_from_numpy(const py::object& depth, const py::object& label, const cv::Mat& dist,
                                    const std::string& what) {
  auto d = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(depth);
  auto l = py::array_t<int32_t, py::array::c_style | py::array::forcecast>::ensure(label);
  if (!d || !l || d.ndim() != 2 || l.ndim() != 2 || d.shape(0) != dist.rows || d.shape(1) != dist.cols ||
      l.shape(0) != dist.rows || l.shape(1) != dist.cols)
    throw FormatError(what + ": occlusion_depth and occlusion_label must both be (H, W)");
  OcclusionImage occ;
  occ.depth = cv::Mat(dist.rows, dist.cols, CV_32F, const_cast<float*>(d.data())).clone();
  occ.label = cv::Mat(dist.rows, dist.cols, CV_32S, const_cast<int32_t*>(l.data())).clone();
  return occ;
}

py::dict result_to_dict(const ScoreResult& r) {
  const py::ssize_t L = r.num_links, N = r.num_hypotheses;
  py::array_t<int32_t> samples({L, N}), inliers({L, N}), best(L);
  py::array_t<float> mean({L, N}), score({L, N});
  std::memcpy(samples.mutable_data(), r.samples.data(), r.samples.size() * 4);
  std::memcpy(inliers.mutable_data(), r.inliers.data(), r.inliers.size() * 4);
  std::memcpy(mean.mutable_data(), r.mean_distance.data(), r.mean_distance.size() * 4);
  std::memcpy(score.mutable_data(), r.score.data(), r.score.size() * 4);
  std::memcpy(best.mutable_data(), r.best.data(), r.best.size() * 4);
  py::dict t;
  t["upload_ms"] = r.timings.upload_ms;
  t["upload_rows"] = r.timings.upload_rows;
  t["dispatch_ms"] = r.timings.dispatch_ms;
  t["readback_ms"] = r.timings.readback_ms;
  t["total_ms"] = r.timings.total_ms;
  py::dict d;
  d["samples"] = samples;
  d["inliers"] = inliers;
  d["mean_distance"] = mean;
  d["score"] = score;
  d["best"] = best;
  d["timings"] = t;
  return d;
}

py::dict samples_to_dict(const std::vector<ContourSample>& s) {
  const py::ssize_t n = static_cast<py::ssize_t>(s.size());
  py::array_t<float> px({n, py::ssize_t(2)}), dir({n, py::ssize_t(2)}), model({n, py::ssize_t(3)}), depth(n);
  auto a = px.mutable_unchecked<2>();
  auto b = dir.mutable_unchecked<2>();
  auto c = model.mutable_unchecked<2>();
  auto d = depth.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    a(i, 0) = s[i].px.x(), a(i, 1) = s[i].px.y();
    b(i, 0) = s[i].dir.x(), b(i, 1) = s[i].dir.y();
    for (int k = 0; k < 3; ++k) c(i, k) = s[i].model[k];
    d(i) = s[i].depth;
  }
  py::dict out;
  out["px"] = px;
  out["dir"] = dir;
  out["model"] = model;
  out["depth"] = depth;
  return out;
}

}  // namespace

void bind_engine(py::module_& m) {
  py::enum_<Pivot>(m, "Pivot").value("MeshCentre", Pivot::MeshCentre).value("Proximal", Pivot::Proximal);

  m.def("viewpoint_hypotheses", [](py::object T, py::object pivot_link, int A, int B, double delta_deg) {
    ViewpointGrid g;
    g.A = A, g.B = B, g.delta_deg = delta_deg;
    F64 p = F64::ensure(pivot_link);
    if (!p || p.size() != 3) throw FormatError("viewpoint_hypotheses: pivot_link: expected 3 numbers");
    Eigen::Vector3d piv(p.data()[0], p.data()[1], p.data()[2]);
    return poses_to_numpy(viewpoint_hypotheses(pose_from_numpy(T, "viewpoint_hypotheses: T_cam_link"), piv, g));
  }, py::arg("T_cam_link"), py::arg("pivot_link"), py::arg("A") = 7, py::arg("B") = 7, py::arg("delta_deg") = 1.0,
     "(2A+1)(2B+1) hypotheses (N, 4, 4) on the latitude/longitude grid about pivot_link (link frame); "
     "index (a+A)*(2B+1) + (b+B), the centre is T_cam_link itself.");

  py::class_<TemplateEngine>(m, "TemplateEngine",
      "Every link's templates at all hypotheses, scored against a distance image in one pass.\n\n"
      "device: None for the default Vulkan device, a device name, or 'cpu' for the C++ reference.\n"
      "Parameters: spacing_px, crease_deg, near_m, inlier_px (L), min_inliers (M), occlusion_margin_m, "
      "occlusion_downsample (the occlusion image's resolution divisor), "
      "orientation_deg (with a direction image: the largest angle between a sample's contour and the nearest "
      "edge for an inlier), threads.")
      .def(py::init([](const Arm& arm, const Camera& camera, py::object device, double spacing_px,
                       double crease_deg, double near_m, double inlier_px, int min_inliers,
                       double occlusion_margin_m, int occlusion_downsample, double orientation_deg, int threads) {
             EngineParams p;
             p.contour.spacing_px = spacing_px;
             p.contour.crease_deg = crease_deg;
             p.contour.near_m = near_m;
             p.inlier_px = inlier_px;
             p.min_inliers = min_inliers;
             p.occlusion_margin_m = occlusion_margin_m;
             p.occlusion_downsample = occlusion_downsample;
             p.orientation_deg = orientation_deg;
             p.threads = threads;
             std::string dev = device.is_none() ? "" : device.cast<std::string>();
             py::gil_scoped_release release;
             return std::make_unique<TemplateEngine>(arm, camera, p, dev);
           }),
           py::arg("arm"), py::arg("camera"), py::arg("device") = py::none(), py::arg("spacing_px") = 3.0,
           py::arg("crease_deg") = 35.0, py::arg("near_m") = 0.01, py::arg("inlier_px") = 8.0,
           py::arg("min_inliers") = 15, py::arg("occlusion_margin_m") = 0.004, py::arg("occlusion_downsample") = 1, py::arg("orientation_deg") = 30.0,
           py::arg("threads") = 0)
      .def_property_readonly("device_name", &TemplateEngine::device_name)
      .def_property_readonly("on_device", &TemplateEngine::on_device)
      .def_property_readonly("num_links", &TemplateEngine::num_links)
      .def("score", [](TemplateEngine& e, py::object distance_image, py::object hypotheses,
                       py::object occ_depth, py::object occ_label, py::object direction) {
        cv::Mat dist = distance_from_numpy(distance_image, e.camera(), "TemplateEngine.score");
        auto hyps = hypotheses_from_numpy(hypotheses, e.num_links(), "TemplateEngine.score");
        OcclusionImage occ;
        const bool use_occ = !occ_depth.is_none() || !occ_label.is_none();
        if (use_occ) occ = occlusion_from_numpy(occ_depth, occ_label, dist, "TemplateEngine.score");
        cv::Mat dir;
        if (!direction.is_none()) dir = direction_from_numpy(direction, dist, "TemplateEngine.score");
        ScoreResult r;
        {
          py::gil_scoped_release release;
          r = e.score(dist, hyps, use_occ ? &occ : nullptr, dir.empty() ? nullptr : &dir);
        }
        return result_to_dict(r);
      }, py::arg("distance_image"), py::arg("hypotheses"), py::arg("occlusion_depth") = py::none(),
         py::arg("occlusion_label") = py::none(), py::arg("direction") = py::none(),
         "distance_image: float32 (H, W) pixels; hypotheses: float64 (n_links, N, 4, 4) T_cam_link;\n"
         "direction: optional float32 (H, W, 2) unit tangent of the nearest edge (EdgeExtractor.process).\n"
         "Returns dict: samples, inliers (int32 (n_links, N)), mean_distance, score (float32 (n_links, N)), "
         "best (int32 (n_links,), -1 = none), timings (dict, ms).")
      .def("templates", [](const TemplateEngine& e, py::object hypotheses) {
        auto hyps = hypotheses_from_numpy(hypotheses, e.num_links(), "TemplateEngine.templates");
        std::vector<std::vector<std::vector<ContourSample>>> t;
        {
          py::gil_scoped_release release;
          t = e.templates(hyps);
        }
        py::list out;
        for (const auto& link : t) {
          py::list l;
          for (const auto& tmpl : link) l.append(samples_to_dict(tmpl));
          out.append(l);
        }
        return out;
      }, py::arg("hypotheses"),
         "Point sets: list per link of list per hypothesis of dict px (n,2), dir (n,2), model (n,3), depth (n,).")
      .def("template", [](const TemplateEngine& e, int link, py::object T) {
        return samples_to_dict(e.make_template(link, pose_from_numpy(T, "TemplateEngine.template: T_cam_link")));
      }, py::arg("link"), py::arg("T_cam_link"));

  m.def("align_chain", [](const TemplateEngine& e, const Arm& arm, py::object T_world_cam, py::object distance,
                          py::object poses, py::object occ_depth, py::object occ_label, int iterations,
                          int recontour_every, double inlier_px, double prior_px, double roll_prior_scale,
                          int max_points, double min_in_image, double max_step_deg, double orientation_power,
                          double occlusion_margin_m, py::object edges, py::object direction, bool edge_search,
                          double search_deg) {
    if (arm.num_links() != e.num_links())
      throw FormatError("align_chain: the arm has " + std::to_string(arm.num_links()) + " links, the engine " +
                        std::to_string(e.num_links()));
    const Pose T_wc = pose_from_numpy(T_world_cam, "align_chain: T_world_cam");
    std::vector<Pose> T = poses_from_numpy(poses, "align_chain: poses");
    if (static_cast<int>(T.size()) != arm.num_links())
      throw FormatError("align_chain: poses: expected (" + std::to_string(arm.num_links()) + ", 4, 4)");
    cv::Mat dist = distance_from_numpy(distance, e.camera(), "align_chain");
    OcclusionImage occ;
    const bool use_occ = !occ_depth.is_none() || !occ_label.is_none();
    if (use_occ) occ = occlusion_from_numpy(occ_depth, occ_label, dist, "align_chain");
    ChainAlignParams p;
    p.iterations = iterations, p.recontour_every = recontour_every, p.inlier_px = inlier_px, p.prior_px = prior_px;
    p.roll_prior_scale = roll_prior_scale, p.max_points = max_points, p.min_in_image = min_in_image;
    p.max_step_deg = max_step_deg, p.orientation_power = orientation_power;
    p.edge_search = edge_search, p.search_deg = search_deg;
    const cv::Mat E = edges.is_none() ? cv::Mat() : edges_from_numpy(edges, dist, "align_chain");
    const cv::Mat dir = direction.is_none() ? cv::Mat() : direction_from_numpy(direction, dist, "align_chain");
    ChainAlignResult r;
    {
      py::gil_scoped_release release;
      r = align_chain(e, arm, T_wc, dist, T, p, use_occ ? &occ : nullptr, occlusion_margin_m, &E, &dir);
    }
    py::dict d;
    d["poses"] = poses_to_numpy(T);
    d["iterations"] = r.iterations;
    d["cost_before"] = r.cost_before;
    d["cost_after"] = r.cost_after;
    d["used"] = r.used;
    d["link_scores"] = r.link_scores;
    d["image_score"] = r.image_score;
    return d;
  }, py::arg("engine"), py::arg("arm"), py::arg("T_world_cam"), py::arg("distance_image"), py::arg("poses"),
     py::arg("occlusion_depth") = py::none(), py::arg("occlusion_label") = py::none(),
     py::arg("iterations") = ChainAlignParams{}.iterations, py::arg("recontour_every") = ChainAlignParams{}.recontour_every,
     py::arg("inlier_px") = ChainAlignParams{}.inlier_px, py::arg("prior_px") = ChainAlignParams{}.prior_px,
     py::arg("roll_prior_scale") = ChainAlignParams{}.roll_prior_scale,
     py::arg("max_points") = ChainAlignParams{}.max_points, py::arg("min_in_image") = ChainAlignParams{}.min_in_image,
     py::arg("max_step_deg") = ChainAlignParams{}.max_step_deg,
     py::arg("orientation_power") = ChainAlignParams{}.orientation_power, py::arg("occlusion_margin_m") = 0.004,
     py::arg("edges") = py::none(), py::arg("direction") = py::none(),
     py::arg("edge_search") = ChainAlignParams{}.edge_search, py::arg("search_deg") = ChainAlignParams{}.search_deg,
     "The chain fit (between steps 12 and 13): every link's rotation about its proximal joint fitted to the "
     "image's edges together: with edges and direction (EdgeExtractor.process with directions=True) and "
     "edge_search, to the edges found along each sample's normal; else down the distance image. "
     "poses: (n, 4, 4) T_world_link, the start. Returns dict: poses (the fit), "
     "iterations, cost_before, cost_after, used (links that pulled), link_scores (mean truncated distance, px), "
     "image_score.");
}

}  // namespace linktrack::py_bind
