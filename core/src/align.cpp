#include "linktrack/align.h"

#include <Eigen/Cholesky>
#include <cmath>

#include "distance_lookup.h"

namespace linktrack {

namespace {


double tukey_weight(double r, double c) {
  if (std::abs(r) >= c) return 0.0;
  const double t = 1.0 - (r / c) * (r / c);
  return t * t;
}


}  // namespace

AlignResult align_link(const TemplateEngine& engine, int link, const cv::Mat& D, const Pose& T0,
                       const AlignParams& params) {
  const Camera& cam = engine.camera();
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy(), skew = cam.K()(0, 1);
  AlignResult res;
  res.T_cam_link = T0;
  std::vector<ContourSample> samples = engine.make_template(link, T0);
  const ChamferScore before = truncated_chamfer(samples, D, params.inlier_px);
  res.score_before = before.score;
  res.inliers = before.inliers;
  // Scale for the prior: a rotation costs like the motion of a point at the link's radius.
  double radius = 0;
  for (const auto& s : samples) radius = std::max(radius, static_cast<double>(s.model.norm()));
  radius = std::max(radius, 0.01);
  Pose T = T0;
  Eigen::Matrix<double, 6, 1> total = Eigen::Matrix<double, 6, 1>::Zero();  // (w, v) from the start
  for (int it = 0; it < params.iterations; ++it) {
    if (it > 0 && params.recontour_every > 0 && it % params.recontour_every == 0)
      samples = engine.make_template(link, T);
    if (samples.empty()) break;
    const size_t stride = params.max_points > 0 ? std::max<size_t>(1, samples.size() / params.max_points) : 1;
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int used = 0;
    for (size_t i = 0; i < samples.size(); i += stride) {
      const Eigen::Vector3d p = T * samples[i].model.cast<double>();
      if (p.z() <= 1e-3) continue;
      const double iz = 1.0 / p.z();
      const double u = fx * p.x() * iz + skew * p.y() * iz + cx, v = fy * p.y() * iz + cy;
      double d;
      Eigen::Vector2d grad;
      if (!detail::bilinear_distance(D, u, v, d, grad)) continue;
      const double w = tukey_weight(d, params.inlier_px);
      if (w <= 0) continue;
      // d(u,v)/dp for the pinhole model, then dp/d(w,v) = [-[p]x | I].
      Eigen::Matrix<double, 2, 3> J_proj;
      J_proj << fx * iz, skew * iz, -(fx * p.x() + skew * p.y()) * iz * iz, 0, fy * iz, -fy * p.y() * iz * iz;
      Eigen::Matrix<double, 3, 6> J_pose;
      J_pose << 0, p.z(), -p.y(), 1, 0, 0, -p.z(), 0, p.x(), 0, 1, 0, p.y(), -p.x(), 0, 0, 0, 1;
      const Eigen::Matrix<double, 1, 6> J = grad.transpose() * J_proj * J_pose;
      H += w * J.transpose() * J;
      g += w * J.transpose() * d;
      ++used;
    }
    if (used < 6) break;
    // Prior towards the start, in pixels per millimetre (translation) and per
    // millimetre at the link radius (rotation), weighted like `used` samples.
    const double wt = params.prior_px * 1000.0, wr = wt * radius;
    Eigen::Matrix<double, 6, 1> prior_w;
    prior_w << wr, wr, wr, wt, wt, wt;
    const double k = used * 1.0;
    for (int j = 0; j < 6; ++j) {
      H(j, j) += k * prior_w[j] * prior_w[j] + 1e-9;
      g[j] += k * prior_w[j] * prior_w[j] * total[j];
    }
    Eigen::Matrix<double, 6, 1> step = -H.ldlt().solve(g);
    const double step_mm = 1000.0 * std::max(step.tail<3>().norm(), step.head<3>().norm() * radius);
    if (step_mm > params.max_step_mm) step *= params.max_step_mm / step_mm;
    Pose D_pose = Pose::Identity();
    D_pose.linear() = exp_so3(step.head<3>());
    D_pose.translation() = step.tail<3>();
    T = D_pose * T;
    total += step;
    res.iterations = it + 1;
    if (step_mm < 1e-3) break;
  }
  const ChamferScore after = truncated_chamfer(engine.make_template(link, T), D, params.inlier_px);
  // Keep the start when the image does not agree better (the prior cannot
  // stop every bad move of a nearly unobservable link).
  if (after.score <= res.score_before) {
    res.T_cam_link = T;
    res.score_after = after.score;
    res.inliers = after.inliers;
    res.samples = after.count;
  } else {
    res.score_after = res.score_before;
    res.samples = before.count;
  }
  return res;
}

}  // namespace linktrack
