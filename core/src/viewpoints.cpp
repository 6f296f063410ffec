#include "linktrack/viewpoints.h"

#include <cmath>

#include "linktrack/error.h"

namespace linktrack {

Eigen::Vector3d grid_pivot(const Link& link, Pivot pivot) {
  if (pivot == Pivot::Proximal) return link.proximal;
  return link.mesh->centre().cast<double>();
}

std::vector<Pose> viewpoint_hypotheses(const Pose& T_cam_link, const Eigen::Vector3d& pivot_link,
                                       const ViewpointGrid& g) {
  if (g.A < 0 || g.B < 0) throw FormatError("viewpoint grid: A and B must be >= 0");
  if (!(g.delta_deg >= 0) || !std::isfinite(g.delta_deg))
    throw FormatError("viewpoint grid: delta_deg must be a non-negative number");
  const Eigen::Vector3d p = T_cam_link * pivot_link;  // pivot in the camera frame
  const double step = g.delta_deg * M_PI / 180.0;
  std::vector<Pose> out(g.size());
  for (int a = -g.A; a <= g.A; ++a)
    for (int b = -g.B; b <= g.B; ++b) {
      // Virtual camera: the camera rotated about p by R = Ry(b) Rx(a);
      // the link seen from it is T_virtual_cam * T_cam_link.
      const Eigen::Matrix3d R = (Eigen::AngleAxisd(b * step, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(a * step, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
      out[g.index(a, b)] = rotation_about(R.transpose(), p) * T_cam_link;
    }
  return out;
}

}  // namespace linktrack
