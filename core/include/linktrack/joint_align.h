// The chain fit in joint space (for arms with typed joints, Arm::kinematics):
// the joint positions q fitted to the image at once, every link posed by
// forward kinematics, so joints stay closed and each link keeps exactly the
// freedom its joints give it (one angle for a revolute joint, two for a
// universal one), within the limits. The same robust residuals as the
// cone model's chain fit (chain_align.h: the edge found along each contour
// sample's normal, or the distance image), damped Gauss-Newton with the
// Jacobian's columns from each joint's world axis, a prior that holds each
// joint near its start as much as its motion moves the links below it, and
// every step clamped to the limits.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "linktrack/arm.h"
#include "linktrack/chain_align.h"
#include "linktrack/pose.h"
#include "linktrack/template_engine.h"

namespace linktrack {

// q: the start on entry, the fit on return (within the limits);
// T_world_link: the poses at the returned q. The parameters and the
// images are those of align_chain, with joint_prior_px for prior_px
// (roll_prior_scale does not apply: a roll joint is held by what it moves).
ChainAlignResult align_joints(const TemplateEngine& engine, const Arm& arm, const Pose& T_world_cam, const cv::Mat& distance,
                              const Pose& T_world_root, Eigen::VectorXd& q, std::vector<Pose>& T_world_link,
                              const ChainAlignParams& params = {}, const OcclusionImage* occlusion = nullptr,
                              double occlusion_margin_m = 0.004, const cv::Mat* edges = nullptr,
                              const cv::Mat* direction = nullptr);

// Per dof: how far (metres) a unit of it moves the farthest joint point or
// mesh-box corner of the links it carries, at least 1 cm (the prior's and the step's scale).
std::vector<double> joint_levers(const Arm& arm, const std::vector<Pose>& frame_poses);

}  // namespace linktrack
