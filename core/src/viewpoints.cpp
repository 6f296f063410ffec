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

std::vector<Pose> joint_cone_hypotheses(const Pose& T_cam_link, const Link& link, const Eigen::Vector3d& parent_axis,
                                        double max_bend_deg, double step_deg) {
  if (!(step_deg > 0) || !std::isfinite(step_deg)) throw FormatError("joint cone: step_deg must be a positive number");
  const double deg = M_PI / 180.0;
  const double max_bend = std::min(std::max(max_bend_deg, 0.0), 180.0) * deg, step = step_deg * deg;
  const Eigen::Vector3d z = parent_axis.normalized(), x = z.unitOrthogonal(), y = z.cross(x);
  const Eigen::Vector3d proximal = T_cam_link * link.proximal;
  const Eigen::Vector3d axis = T_cam_link.linear() * link.axis();
  std::vector<Pose> out{T_cam_link};
  const int rings = static_cast<int>(std::floor(max_bend / step + 1e-9));
  for (int k = 0; k <= rings; ++k) {
    const double bend = k * step;
    const int around = k == 0 ? 1 : std::max(3, static_cast<int>(std::ceil(2 * M_PI * std::sin(bend) / step)));
    for (int j = 0; j < around; ++j) {
      const double phi = 2 * M_PI * j / around;
      const Eigen::Vector3d d = std::cos(bend) * z + std::sin(bend) * (std::cos(phi) * x + std::sin(phi) * y);
      out.push_back(rotation_about(rotation_between(axis, d), proximal) * T_cam_link);
    }
  }
  return out;
}

std::vector<Eigen::VectorXd> joint_group_grid(const Kinematics& kin, const std::vector<int>& group, const Eigen::VectorXd& q,
                                              double step_deg, double max_deg) {
  if (!(step_deg > 0) || !(max_deg >= 0)) throw FormatError("joint_group_grid: step_deg must be positive and max_deg not negative");
  const double step = step_deg * M_PI / 180.0, reach = max_deg * M_PI / 180.0;
  std::vector<std::vector<double>> values(group.size());
  for (size_t i = 0; i < group.size(); ++i) {
    const int d = group[i];
    const double lo = kin.lower()[d], hi = kin.upper()[d];
    if (kin.dof(d).type == JointType::Prismatic) {
      for (int k = 0; k <= 10; ++k) values[i].push_back(lo + (hi - lo) * k / 10.0);
      continue;
    }
    const double a = std::max(lo, q[d] - reach), b = std::min(hi, q[d] + reach);
    // Evenly over [a, b], about step apart, ends included.
    const int count = std::max(1, static_cast<int>(std::ceil((b - a) / step - 1e-9)));
    for (int k = 0; k <= count; ++k) values[i].push_back(a + (b - a) * k / count);
  }
  std::vector<Eigen::VectorXd> out;
  Eigen::VectorXd current(group.size());
  for (size_t i = 0; i < group.size(); ++i) current[i] = q[group[i]];
  out.push_back(current);
  std::vector<size_t> at(group.size(), 0);
  while (!group.empty()) {
    Eigen::VectorXd v(group.size());
    for (size_t i = 0; i < group.size(); ++i) v[i] = values[i][at[i]];
    out.push_back(v);
    size_t i = 0;
    while (i < group.size() && ++at[i] == values[i].size()) at[i++] = 0;
    if (i == group.size()) break;
  }
  return out;
}

}  // namespace linktrack
