#include "linktrack/prediction.h"

#include "linktrack/error.h"

namespace linktrack {

namespace {

// The pose a fraction `f` of the way from identity to the rigid motion D.
Pose scale_motion(const Pose& D, double f) {
  Pose out = Pose::Identity();
  out.linear() = exp_so3(f * log_so3(D.rotation()));
  out.translation() = f * D.translation();
  return out;
}

}  // namespace

std::vector<Pose> predict_link_poses(const Arm& arm, const std::vector<Pose>& last, const std::vector<Pose>& previous,
                                     const std::vector<bool>& tracked, bool have_previous, const MotionParams& params) {
  const size_t n = static_cast<size_t>(arm.num_links());
  if (last.size() != n || previous.size() != n || tracked.size() != n)
    throw FormatError("predict_link_poses: expected one pose and state per link (" + std::to_string(n) + ")");
  if (params.model != MotionModel::Velocity || !have_previous) return last;
  std::vector<Pose> out(n);
  for (int l : arm.order()) {
    if (tracked[l]) {
      const Pose D = last[l] * previous[l].inverse();  // last motion, world frame
      out[l] = scale_motion(D, params.damping) * last[l];
      continue;
    }
    const int parent = arm.parent_link(l);  // parents come first in arm.order()
    out[l] = parent < 0 ? last[l] : Pose(out[parent] * last[parent].inverse() * last[l]);
  }
  return out;
}

Eigen::VectorXd predict_joints(const Kinematics& kin, const Eigen::VectorXd& last, const Eigen::VectorXd& previous,
                               const std::vector<bool>& tracked, bool have_previous, const MotionParams& params) {
  const int nd = kin.num_dofs();
  if (last.size() != nd || previous.size() != nd || static_cast<int>(tracked.size()) != kin.num_links())
    throw FormatError("predict_joints: expected " + std::to_string(nd) + " joint positions and " +
                      std::to_string(kin.num_links()) + " tracked flags");
  Eigen::VectorXd q = last;
  if (!have_previous || params.model == MotionModel::Constant) return q;
  for (int d = 0; d < nd; ++d) {
    const int l = kin.dof_link(d);
    if (l >= 0 && tracked[l]) q[d] += params.damping * (last[d] - previous[d]);
  }
  return kin.clamp(q);
}

}  // namespace linktrack
