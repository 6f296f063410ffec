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

std::vector<Pose> joint_cone_hypotheses(const Pose& T, const Eigen::Vector3d& pivot_link,
                                        const Eigen::Vector3d& axis_link, const Eigen::Vector3d& parent_axis,
                                        double max_deg, double step_deg, int azimuths) {
  if (!(step_deg > 0) || !(max_deg >= 0) || azimuths < 1)
    throw FormatError("joint_cone_hypotheses: step_deg must be positive, max_deg >= 0, azimuths >= 1");
  if (!(axis_link.norm() > 0) || !(parent_axis.norm() > 0))
    throw FormatError("joint_cone_hypotheses: the axes must be non-zero vectors");
  const Eigen::Vector3d p = T * pivot_link;
  const Eigen::Vector3d a = (T.linear() * axis_link).normalized(), c = parent_axis.normalized();
  const Eigen::Vector3d u = c.unitOrthogonal(), v = c.cross(u);
  std::vector<Pose> out;
  auto add = [&](const Eigen::Vector3d& d) { out.push_back(rotation_about(rotation_between(a, d), p) * T); };
  add(c);
  const int rings = static_cast<int>(std::floor(max_deg / step_deg + 1e-9));
  for (int i = 1; i <= rings; ++i) {
    const double theta = i * step_deg * M_PI / 180.0;
    for (int k = 0; k < azimuths; ++k) {
      const double phi = 2.0 * M_PI * k / azimuths;
      add(std::cos(theta) * c + std::sin(theta) * (std::cos(phi) * u + std::sin(phi) * v));
    }
  }
  return out;
}

}  // namespace linktrack
