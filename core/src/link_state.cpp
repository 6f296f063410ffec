// The state test (method step 13, after the chain fit): whether a link the
// grid search found still sits well on the image's edges at its fitted pose.
#include <algorithm>

#include "linktrack/tracker.h"
#include "tracker_internal.h"

namespace linktrack {

double detail::tube_width(const Link& link) {
  const Eigen::Vector3d a = link.proximal, u = (link.distal - link.proximal).normalized();
  std::vector<double> r;
  for (const Eigen::Vector3f& v : link.mesh->vertices()) {
    const Eigen::Vector3d d = v.cast<double>() - a;
    r.push_back((d - d.dot(u) * u).norm());
  }
  if (r.empty() || !u.allFinite()) return 0.0;
  const size_t k = std::min(r.size() - 1, static_cast<size_t>(0.9 * r.size()));
  std::nth_element(r.begin(), r.begin() + k, r.end());
  return 2.0 * r[k];
}

bool Tracker::sits_well(int l, const Pose& T_world_link, const EdgeResult& edges, const Pose& T_cam_world) const {
  const auto tmpl = engine_.make_template(l, T_cam_world * T_world_link);
  const ChamferScore sc = chamfer(tmpl, edges, false);
  if (!(sc.count > 0 && sc.score <= config_.states.max_score_px && sc.inliers >= config_.states.min_inlier_ratio * sc.count &&
        sc.inliers >= config_.engine.min_inliers))
    return false;
  if (!(config_.states.min_oriented_ratio > 0)) return true;
  const Link& link = arm_.links()[l];
  const double z = (T_cam_world * T_world_link * (0.5 * (link.proximal + link.distal))).z();
  const double width_px = z > 0 ? width_m_[l] * engine_.camera().fx() / z : 0.0;
  if (width_px < config_.states.oriented_min_width_px) return true;
  const ChamferScore o = chamfer(tmpl, edges, true);
  return o.inliers >= config_.states.min_oriented_ratio * o.count;
}

}  // namespace linktrack
