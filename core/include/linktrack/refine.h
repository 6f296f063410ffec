// Cooperative refinement (method step 15, with image evidence): every
// link's pose adjusted at once so that the joints close, no link moves far
// from its step-13/14 estimate, the links seen in the image stay on their
// edges, and (optionally) the joint limits hold. One NLopt SLSQP run with
// analytic gradients over 6 DOF per link.
//
//   std::vector<Pose> poses = ...;   // after steps 13 and 14
//   std::vector<RefineLinkInput> in(n);
//   in[i].tracked = true; in[i].model_points = <the link's template samples' model points>;
//   RefineResult r = refine_arm(arm, edges.pinhole(), T_world_cam, edges_result.distance, in, poses);
//
// The energy (all terms dimensionless; `u` = length_unit_m, 1 mm by default,
// about 1 px at the working distance, so the default weights balance):
//   E = alpha * sum_joints rho(d_j / u)           joint gaps, plus the base
//                                                 link's proximal point to the mount
//     + beta  * sum_links  rho(|x_i|)             motion from the estimate
//     + gamma * sum_tracked mean_k psi(D(pi(p_k)))  image evidence
// with
//  - rho(s) = sqrt(s^2 + eps^2) - eps, eps = 0.1: a smooth |s| (Charbonnier),
//    so a gap or a motion costs in proportion to its length, like the
//    patent's sum of distances, yet has a gradient at zero;
//  - x_i the link's increment: translation of its centre (midpoint of its
//    proximal and distal points) in units u, and rotation about that centre
//    as so(3) times half the link's length, in units u: |x_i| = 1 moves the
//    joint points by about u whichever way the link moves. The same scaling
//    makes the problem well conditioned for the optimiser;
//  - D the distance image (bilinear), pi the pinhole projection through
//    T_world_cam, psi(D) = D - D^2 / (2 L) for D < L, L / 2 beyond
//    (L = inlier_px): the truncated distance made smooth (slope 1 on an
//    edge, no pull from points farther than L, like the engine's outliers);
//    its gradient is the exact derivative of the bilinear interpolant, so
//    the cost and its gradient agree to rounding;
//  - joint limits: bend_j <= max_bend_deg as SLSQP inequality constraints
//    cos(max_bend) - a_parent . a_child <= 0.
// With skip_consistent, an estimate whose joints are closed and bends within
// their limits is kept as it is (stop: "consistent").
// A result that is worse than the start (higher energy, or violating the
// limits more) is not taken: the estimate is kept. With joint_limits, any
// bend still past its limit at the end (SLSQP stopped by the budget while
// slightly infeasible, or a kept estimate that violates them) is then
// turned back onto the limit by enforce_joint_limits (topology.h).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/pose.h"

namespace linktrack {

struct RefineParams {
  double alpha = 1.0;          // weight of the joint gaps (per length unit)
  double beta = 0.05;          // weight of the motion from the estimate (per length unit)
  double gamma = 1.0;          // weight of the image evidence (per pixel of mean robust distance)
  double inlier_px = 8.0;      // L: points farther than this from an edge do not pull
  bool joint_limits = true;    // bend <= max_bend_deg as constraints
  int max_evaluations = 200;   // energy+gradient evaluations at most (a deterministic budget)
  double time_budget_ms = 0.0; // wall-clock budget of the optimiser (0: none; results would depend on the load)
  double length_unit_m = 1e-3; // u: gaps and motions are measured in this unit
  double max_step = 30.0;      // bound on each increment coordinate, in units u
  // Per tracked link: more model points than this are thinned evenly (0 =
  // keep all). The cost of an evaluation grows with the points, and a few
  // hundred contour samples pin a rigid link no better than 150 do.
  int max_points = 150;
  // The optimiser runs only on an inconsistent estimate: a joint (or the
  // mount) open by more than consistent_gap_m, or a bend past its limit.
  // Where the chain is closed and within its limits the patent's terms are
  // at their minimum and the image term alone moved the chain fit's links by
  // nothing worth its cost (docs/measurements.md).
  bool skip_consistent = false;
  double consistent_gap_m = 1e-4;
};

struct RefineLinkInput {
  bool tracked = false;                       // image evidence only for tracked links
  std::vector<Eigen::Vector3f> model_points;  // contour sample points in the link frame
};

struct RefineResult {
  double cost_before = 0, cost_after = 0;    // E at the estimate and at the result
  int evaluations = 0;
  double ms = 0;
  std::vector<double> gaps_before, gaps_after;    // per joint (as joint_gaps), metres
  // Per link: the truncated chamfer score (mean of min(D, inlier_px) over
  // its model points as used, i.e. after thinning, as the engine scores)
  // before and after; 0 for links without image evidence.
  std::vector<double> image_before, image_after;
  double max_bend_excess_deg = 0;  // after: the largest bend beyond its limit (0 when all hold)
  bool kept_estimate = false;      // true when the optimiser's result was not better than the start
  std::string stop;                // why the optimiser stopped
};

// links and T_world_link: one entry per link (FormatError otherwise).
// distance: CV_32F of the pinhole camera's size (it may be empty when no
// link is tracked). T_world_link holds the estimates on entry, the result on return.
RefineResult refine_arm(const Arm& arm, const Camera& pinhole, const Pose& T_world_cam, const cv::Mat& distance,
                        const std::vector<RefineLinkInput>& links, std::vector<Pose>& T_world_link,
                        const RefineParams& params = {});

// The energy and its gradient with respect to the 6n increments (rotation
// then translation per link, in the scaled units above) at increment x, for
// tests and tools; the constraints are not part of it.
class RefineProblem {
 public:
  RefineProblem(const Arm& arm, const Camera& pinhole, const Pose& T_world_cam, const cv::Mat& distance,
                const std::vector<RefineLinkInput>& links, const std::vector<Pose>& T_world_link,
                const RefineParams& params);
  ~RefineProblem();
  RefineProblem(RefineProblem&&) noexcept;
  RefineProblem& operator=(RefineProblem&&) noexcept;

  int dimension() const;
  double energy(const Eigen::VectorXd& x, Eigen::VectorXd* gradient = nullptr) const;
  // Joint-limit constraints c_j(x) = cos(max_bend) - a_parent . a_child (<= 0 holds) and their Jacobian.
  Eigen::VectorXd constraints(const Eigen::VectorXd& x, Eigen::MatrixXd* jacobian = nullptr) const;
  // The poses at increment x, and the increment of given poses.
  std::vector<Pose> poses(const Eigen::VectorXd& x) const;
  Eigen::VectorXd increments(const std::vector<Pose>& T_world_link) const;
  // Per link: mean of min(D, inlier_px) over its model points at increment x (0 without evidence).
  std::vector<double> image_scores(const Eigen::VectorXd& x) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace linktrack
