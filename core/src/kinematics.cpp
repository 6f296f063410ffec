#include "linktrack/kinematics.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

#include "linktrack/error.h"

namespace linktrack {

const char* to_string(JointType t) {
  switch (t) {
    case JointType::Fixed: return "fixed";
    case JointType::Revolute: return "revolute";
    case JointType::Continuous: return "continuous";
    case JointType::Prismatic: return "prismatic";
  }
  return "?";
}

namespace {

Pose joint_motion(const KinematicJoint& j, double q) {
  Pose M = Pose::Identity();
  if (j.type == JointType::Revolute || j.type == JointType::Continuous)
    M.linear() = Eigen::AngleAxisd(q, j.axis).toRotationMatrix();
  else if (j.type == JointType::Prismatic)
    M.translation() = q * j.axis;
  return M;
}

}  // namespace

Kinematics::Kinematics(std::vector<KinematicFrame> frames, std::vector<KinematicJoint> joints, int num_links,
                       const std::string& where)
    : frames_(std::move(frames)), joints_(std::move(joints)) {
  const int nf = static_cast<int>(frames_.size());
  if (nf == 0) throw FormatError(where + ": the robot has no links");
  if (frames_[0].joint >= 0) throw FormatError(where + ": link '" + frames_[0].name + "': the root cannot have a parent joint");
  std::vector<std::vector<int>> children(nf);
  for (int f = 1; f < nf; ++f) {
    const int j = frames_[f].joint;
    if (j < 0 || j >= static_cast<int>(joints_.size()) || joints_[j].child != f)
      throw FormatError(where + ": link '" + frames_[f].name + "' is not connected to the root link '" + frames_[0].name + "'");
    children[joints_[j].parent].push_back(f);
  }
  for (KinematicJoint& j : joints_) {
    const std::string f = where + ": joint '" + j.name + "'";
    if (j.parent < 0 || j.parent >= nf || j.child <= 0 || j.child >= nf) throw FormatError(f + ": names a link that does not exist");
    if (!j.origin.matrix().allFinite()) throw FormatError(f + ": origin: must be finite");
    if (j.type != JointType::Fixed) {
      const double n = j.axis.norm();
      if (!std::isfinite(n) || n < 1e-9) throw FormatError(f + ": axis: must be a non-zero vector");
      j.axis /= n;
    }
    if (j.type == JointType::Continuous) {
      j.lower = -std::numeric_limits<double>::infinity();
      j.upper = std::numeric_limits<double>::infinity();
    } else if (j.type != JointType::Fixed) {
      if (std::isnan(j.lower) || std::isnan(j.upper)) throw FormatError(f + ": limit: lower and upper must be numbers");
      if (j.lower > j.upper)
        throw FormatError(f + ": limit: lower (" + std::to_string(j.lower) + ") is above upper (" + std::to_string(j.upper) + ")");
    }
  }
  // Parents before children; a frame reached twice or never means a cycle or a second root.
  std::vector<char> seen(nf, 0);
  order_ = {0};
  seen[0] = 1;
  for (size_t i = 0; i < order_.size(); ++i)
    for (int c : children[order_[i]]) {
      if (seen[c]) throw FormatError(where + ": link '" + frames_[c].name + "': the joints form a cycle");
      seen[c] = 1;
      order_.push_back(c);
    }
  for (int f = 0; f < nf; ++f)
    if (!seen[f]) throw FormatError(where + ": link '" + frames_[f].name + "': the joints form a cycle (it is not below the root '" +
                                    frames_[0].name + "')");

  link_frame_.assign(num_links, -1);
  for (int f = 0; f < nf; ++f) {
    const int l = frames_[f].link;
    if (l < 0) continue;
    if (l >= num_links || link_frame_[l] >= 0) throw FormatError(where + ": link '" + frames_[f].name + "': bad arm link index");
    link_frame_[l] = f;
  }
  for (int l = 0; l < num_links; ++l)
    if (link_frame_[l] < 0) throw FormatError(where + ": arm link " + std::to_string(l) + " has no frame");

  for (size_t j = 0; j < joints_.size(); ++j)
    if (joints_[j].type != JointType::Fixed) {
      joints_[j].dof = static_cast<int>(dof_joint_.size());
      dof_joint_.push_back(static_cast<int>(j));
    }
  const int nd = num_dofs();
  lower_.resize(nd), upper_.resize(nd);
  for (int k = 0; k < nd; ++k) lower_[k] = dof(k).lower, upper_[k] = dof(k).upper;

  // Per link: every dof above it; its own group up to the next arm link.
  link_dofs_.assign(num_links, {});
  group_dofs_.assign(num_links, {});
  parent_link_.assign(num_links, -1);
  for (int l = 0; l < num_links; ++l) {
    bool in_group = true;
    for (int f = link_frame_[l]; frames_[f].joint >= 0;) {
      const KinematicJoint& j = joints_[frames_[f].joint];
      if (j.dof >= 0) {
        link_dofs_[l].insert(link_dofs_[l].begin(), j.dof);
        if (in_group) group_dofs_[l].insert(group_dofs_[l].begin(), j.dof);
      }
      f = j.parent;
      if (in_group && frames_[f].link >= 0) {
        in_group = false;
        parent_link_[l] = frames_[f].link;
      }
    }
  }
  dof_link_.assign(nd, -1);
  for (int k = 0; k < nd; ++k) {
    // The nearest arm link below: breadth-first from the joint's child frame.
    std::vector<int> queue{dof(k).child};
    for (size_t i = 0; i < queue.size() && dof_link_[k] < 0; ++i) {
      if (frames_[queue[i]].link >= 0) {
        dof_link_[k] = frames_[queue[i]].link;
        break;
      }
      for (int c : children[queue[i]]) queue.push_back(c);
    }
  }
}

std::vector<std::string> Kinematics::dof_names() const {
  std::vector<std::string> out;
  for (int k = 0; k < num_dofs(); ++k) out.push_back(dof(k).name);
  return out;
}

Eigen::VectorXd Kinematics::clamp(const Eigen::VectorXd& q) const { return q.cwiseMax(lower_).cwiseMin(upper_); }

std::vector<Pose> Kinematics::frame_poses(const Pose& T_world_root, const Eigen::VectorXd& q) const {
  if (q.size() != num_dofs())
    throw FormatError("Kinematics: " + std::to_string(q.size()) + " joint positions for " + std::to_string(num_dofs()) + " moving joints");
  std::vector<Pose> T(frames_.size(), Pose::Identity());
  T[0] = T_world_root;
  for (size_t i = 1; i < order_.size(); ++i) {
    const int f = order_[i];
    const KinematicJoint& j = joints_[frames_[f].joint];
    T[f] = T[j.parent] * j.origin * joint_motion(j, j.dof >= 0 ? q[j.dof] : 0.0);
  }
  return T;
}

std::vector<Pose> Kinematics::link_poses_of_frames(const std::vector<Pose>& frame_poses) const {
  std::vector<Pose> out(link_frame_.size());
  for (size_t l = 0; l < link_frame_.size(); ++l) out[l] = frame_poses[link_frame_[l]];
  return out;
}

std::vector<Pose> Kinematics::link_poses(const Pose& T_world_root, const Eigen::VectorXd& q) const {
  return link_poses_of_frames(frame_poses(T_world_root, q));
}

std::vector<JointMotion> Kinematics::motions(const std::vector<Pose>& T) const {
  std::vector<JointMotion> out(num_dofs());
  for (int k = 0; k < num_dofs(); ++k) {
    const KinematicJoint& j = dof(k);
    // The axis is fixed in the joint frame before and after the motion alike.
    const Pose Tj = T[j.parent] * j.origin;
    out[k].axis = Tj.linear() * j.axis;
    out[k].point = Tj.translation();
    out[k].prismatic = j.type == JointType::Prismatic;
  }
  return out;
}

Eigen::VectorXd Kinematics::inverse(Pose& T_world_root, const std::vector<Pose>& target, const std::vector<bool>& use,
                                    const Eigen::VectorXd& q0, bool free_root, const InverseParams& params) const {
  const int nl = num_links(), nd = num_dofs();
  if (static_cast<int>(target.size()) != nl || static_cast<int>(use.size()) != nl)
    throw FormatError("Kinematics.inverse: " + std::to_string(target.size()) + " poses for " + std::to_string(nl) + " links");
  const int nr = free_root ? 6 : 0, dim = nd + nr;
  Eigen::VectorXd q = clamp(q0);
  const double wr = params.rotation_weight_m;
  auto residual = [&](const std::vector<Pose>& L, Eigen::VectorXd& r) {
    r.resize(6 * nl);
    r.setZero();
    for (int l = 0; l < nl; ++l) {
      if (!use[l]) continue;
      r.segment<3>(6 * l) = target[l].translation() - L[l].translation();
      r.segment<3>(6 * l + 3) = wr * log_so3(target[l].linear() * L[l].linear().transpose());
    }
    return r.squaredNorm();
  };
  std::vector<Pose> F = frame_poses(T_world_root, q);
  Eigen::VectorXd r;
  double cost = residual(link_poses_of_frames(F), r);
  double lambda = 1e-6;
  for (int it = 0; it < params.iterations; ++it) {
    const std::vector<Pose> L = link_poses_of_frames(F);
    const std::vector<JointMotion> m = motions(F);
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(6 * nl, dim);
    for (int l = 0; l < nl; ++l) {
      if (!use[l]) continue;
      const Eigen::Vector3d x = L[l].translation();
      for (int k : link_dofs_[l]) {
        J.block<3, 1>(6 * l, k) = m[k].velocity(x);
        if (!m[k].prismatic) J.block<3, 1>(6 * l + 3, k) = wr * m[k].axis;
      }
      if (free_root) {
        // Root twist: a rotation w about the root's origin and a translation v.
        const Eigen::Vector3d c = T_world_root.translation();
        for (int a = 0; a < 3; ++a) {
          const Eigen::Vector3d e = Eigen::Vector3d::Unit(a);
          J.block<3, 1>(6 * l, nd + a) = e.cross(x - c);
          J.block<3, 1>(6 * l + 3, nd + a) = wr * e;
          J.block<3, 1>(6 * l, nd + 3 + a) = e;
        }
      }
    }
    const Eigen::MatrixXd H = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      Eigen::MatrixXd A = H;
      A.diagonal() += lambda * (H.diagonal().array() + 1e-9).matrix();
      const Eigen::VectorXd step = A.ldlt().solve(g);
      if (!step.allFinite()) break;
      Eigen::VectorXd q1 = clamp(q + step.head(nd));
      Pose root1 = T_world_root;
      if (free_root) {
        const Eigen::Vector3d c = T_world_root.translation();
        root1 = Pose::Identity();
        root1.linear() = exp_so3(step.segment<3>(nd)) * T_world_root.linear();
        root1.translation() = c + step.segment<3>(nd + 3);
      }
      std::vector<Pose> F1 = frame_poses(root1, q1);
      Eigen::VectorXd r1;
      const double c1 = residual(link_poses_of_frames(F1), r1);
      if (c1 <= cost) {
        const double moved = (q1 - q).norm() + (free_root ? step.tail(6).norm() : 0.0);
        q = q1, T_world_root = root1, F = std::move(F1), r = r1, cost = c1;
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        if (moved < params.tolerance) return q;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  return q;
}

}  // namespace linktrack
