// Joint-space kinematics of an arm described by typed joints (a URDF
// robot): a tree of frames, each hanging from its parent by one joint
// (fixed, revolute, continuous or prismatic), the joint positions q, and
// the root frame's pose in the world. Forward kinematics gives every frame's
// pose from q; the geometric Jacobian's columns come from each moving
// joint's world axis and point; inverse kinematics finds the q (within the
// limits) nearest a set of link poses.
//
//   Kinematics k = ...;                  // Arm::kinematics() of a URDF arm
//   auto T = k.link_poses(T_world_root, q);   // T_world_link per arm link
//   Eigen::VectorXd q2 = k.inverse(T_world_root, T, use, q0);
//
// Arm links (the frames with geometry) are a subset of the frames; frames
// without geometry only carry joints (a universal joint is two revolute
// joints through such a frame).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "linktrack/pose.h"

namespace linktrack {

enum class JointType { Fixed, Revolute, Continuous, Prismatic };
const char* to_string(JointType t);

struct KinematicJoint {
  std::string name;
  JointType type = JointType::Fixed;
  int parent = -1;                   // parent frame
  int child = -1;                    // child frame
  Pose origin = Pose::Identity();    // the joint frame in the parent frame (before the motion)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit, in the joint frame
  double lower = 0, upper = 0;       // radians or metres; +-infinity for continuous
  int dof = -1;                      // index into q; -1 for a fixed joint
};

struct KinematicFrame {
  std::string name;
  int joint = -1;  // the joint it hangs from; -1 for the root
  int link = -1;   // the arm link it is, -1 for a frame without geometry
};

// A moving joint's motion at a posture, in the world: a revolute joint
// turns points x by axis x (x - point) per radian, a prismatic one moves them
// by axis per metre.
struct JointMotion {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ(), point = Eigen::Vector3d::Zero();
  bool prismatic = false;
  Eigen::Vector3d velocity(const Eigen::Vector3d& x) const { return prismatic ? axis : Eigen::Vector3d(axis.cross(x - point)); }
};

struct InverseParams {
  int iterations = 50;
  double rotation_weight_m = 0.05;  // a radian of orientation error weighs like this many metres
  double tolerance = 1e-10;         // stop when the step's norm is below this
};

class Kinematics {
 public:
  Kinematics() = default;
  // frames[0] must be the root; every other frame's joint names its parent
  // frame. Validated (FormatError naming `where`, the joint and the problem):
  // frame/joint consistency, unit axes, lower <= upper, finite origins.
  Kinematics(std::vector<KinematicFrame> frames, std::vector<KinematicJoint> joints, int num_links,
             const std::string& where);

  const std::vector<KinematicFrame>& frames() const { return frames_; }
  const std::vector<KinematicJoint>& joints() const { return joints_; }
  int num_dofs() const { return static_cast<int>(dof_joint_.size()); }
  int num_links() const { return static_cast<int>(link_frame_.size()); }
  // The moving joints in q's order.
  const KinematicJoint& dof(int k) const { return joints_[dof_joint_[k]]; }
  std::vector<std::string> dof_names() const;
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  Eigen::VectorXd clamp(const Eigen::VectorXd& q) const;
  // The frame of arm link l.
  int link_frame(int l) const { return link_frame_[l]; }
  // The root is the world frame itself (a URDF root named "world").
  bool root_is_world() const { return root_is_world_; }
  void set_root_is_world(bool w) { root_is_world_ = w; }

  // The moving joints that move link l (its ancestors' dofs), root first.
  const std::vector<int>& link_dofs(int l) const { return link_dofs_[l]; }
  // The dofs between link l and the nearest arm link above it (l's own
  // joint group: one for a revolute joint, two for a universal one; empty
  // for the root link or a link bolted to its parent).
  const std::vector<int>& group_dofs(int l) const { return group_dofs_[l]; }
  // The arm link nearest above link l (-1 for none).
  int parent_link(int l) const { return parent_link_[l]; }
  // The arm link a dof moves first (the nearest arm link below its joint), -1 if none.
  int dof_link(int k) const { return dof_link_[k]; }

  // T_world_frame of every frame.
  std::vector<Pose> frame_poses(const Pose& T_world_root, const Eigen::VectorXd& q) const;
  // T_world_link of every arm link.
  std::vector<Pose> link_poses(const Pose& T_world_root, const Eigen::VectorXd& q) const;
  std::vector<Pose> link_poses_of_frames(const std::vector<Pose>& frame_poses) const;
  // Every dof's motion at the posture whose frame poses are given.
  std::vector<JointMotion> motions(const std::vector<Pose>& frame_poses) const;

  // The q within the limits whose link poses are nearest T_world_link over
  // the links with use[l] (weighted pose error, Gauss-Newton with
  // Levenberg damping, from q0). free_root: the root pose is solved too
  // (returned in T_world_root).
  Eigen::VectorXd inverse(Pose& T_world_root, const std::vector<Pose>& T_world_link, const std::vector<bool>& use,
                          const Eigen::VectorXd& q0, bool free_root = false, const InverseParams& params = {}) const;

 private:
  std::vector<KinematicFrame> frames_;
  std::vector<KinematicJoint> joints_;
  std::vector<int> dof_joint_, link_frame_, parent_link_, dof_link_;
  std::vector<std::vector<int>> link_dofs_, group_dofs_;
  std::vector<int> order_;  // frames, parents first
  Eigen::VectorXd lower_, upper_;
  bool root_is_world_ = false;
};

}  // namespace linktrack
