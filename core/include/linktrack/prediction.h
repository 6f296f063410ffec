// Prediction (method step 4's "current pose"): where each link should be in
// the new frame, from its last two poses, before the image is looked at.
//
// A link the image gave last frame (tracked) moves on as it moved: its last
// world-frame motion, damped. A link it did not give (filled or lost) never
// showed a motion of its own, only the filling's answers to its neighbours'
// motion; extrapolating those made the joint angles of links out of view
// random-walk (on the sample, link 5's bend grew from 15 to 22 degrees in 25
// frames out of view while its true bend fell to 8). Such a link keeps its
// joint instead: its pose relative to its parent is carried by the parent's
// prediction (the base link, without a parent, stays where it was).
#pragma once

#include <string>
#include <vector>

#include "linktrack/arm.h"
#include "linktrack/pose.h"

namespace linktrack {

// Velocity: a tracked link moves on as it moved (damped), the others keep
// their joints; Constant: every link keeps its last pose.
enum class MotionModel { Velocity, Constant };

struct MotionParams {
  MotionModel model = MotionModel::Velocity;
  double damping = 0.7;  // the share of the last motion carried on
};

// last, previous: every link's world pose at the last two frames;
// tracked: whether the image gave each link at the last frame.
// have_previous false (the first frame after a reset): the last poses.
std::vector<Pose> predict_link_poses(const Arm& arm, const std::vector<Pose>& last, const std::vector<Pose>& previous,
                                     const std::vector<bool>& tracked, bool have_previous, const MotionParams& params);

// The same rule in joint space (typed joints): a joint whose first link
// below it was tracked moves on at its last velocity (damped), the others
// keep their positions; within the limits.
Eigen::VectorXd predict_joints(const Kinematics& kinematics, const Eigen::VectorXd& last, const Eigen::VectorXd& previous,
                               const std::vector<bool>& tracked, bool have_previous, const MotionParams& params);

}  // namespace linktrack
