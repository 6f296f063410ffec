#include "linktrack/joint_align.h"

#include <Eigen/Cholesky>
#include <cmath>

#include "fit_residuals.h"
#include "linktrack/error.h"

namespace linktrack {

std::vector<double> joint_levers(const Arm& arm, const std::vector<Pose>& F) {
  const Kinematics& k = *arm.kinematics();
  const std::vector<JointMotion> m = k.motions(F);
  const std::vector<Pose> L = k.link_poses_of_frames(F);
  std::vector<double> lever(k.num_dofs(), 0.01);
  for (int l = 0; l < arm.num_links(); ++l) {
    // The link's joint points and its mesh box's corners: a roll joint moves the links it carries by their width.
    const Link& link = arm.links()[l];
    const Eigen::Vector3d lo = link.mesh->bbox_min().cast<double>(), hi = link.mesh->bbox_max().cast<double>();
    std::vector<Eigen::Vector3d> pts{link.proximal, link.distal};
    for (int c = 0; c < 8; ++c) pts.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
    for (int d : k.link_dofs(l))
      for (const Eigen::Vector3d& p : pts) lever[d] = std::max(lever[d], m[d].velocity(L[l] * p).norm());
  }
  return lever;
}

ChainAlignResult align_joints(const TemplateEngine& engine, const Arm& arm, const Pose& T_world_cam, const cv::Mat& D,
                              const Pose& T_world_root, Eigen::VectorXd& q, std::vector<Pose>& T_world_link,
                              const ChainAlignParams& params, const OcclusionImage* occlusion, double occlusion_margin_m,
                              const cv::Mat* edges, const cv::Mat* direction) {
  if (!arm.kinematics()) throw FormatError("align_joints: the arm has no typed joints (a cone-model arm: use align_chain)");
  const Kinematics& kin = *arm.kinematics();
  const int n = arm.num_links(), nd = kin.num_dofs();
  if (q.size() != nd)
    throw FormatError("align_joints: " + std::to_string(q.size()) + " joint positions for " + std::to_string(nd) + " moving joints");
  const Pose T_cam_world = T_world_cam.inverse();
  const detail::EdgeResiduals residuals(engine.camera(), T_cam_world, D, params, edges, direction, "align_joints");
  ChainAlignResult res;

  q = kin.clamp(q);
  const Eigen::VectorXd start = q;
  std::vector<Pose> F = kin.frame_poses(T_world_root, q);
  std::vector<Pose> T = kin.link_poses_of_frames(F);
  const std::vector<double> lever = joint_levers(arm, F);
  detail::FitSamples samples;
  for (int it = 0; it < params.iterations && nd > 0; ++it) {
    if (it % std::max(1, params.recontour_every) == 0)
      detail::collect_samples(engine, T_cam_world, T, params, occlusion, occlusion_margin_m, samples);
    const std::vector<JointMotion> m = kin.motions(F);
    // Per link, over its own dofs only (the rest of H is zero for it); assembled in link order.
    struct Sums {
      Eigen::MatrixXd H;
      Eigen::VectorXd g;
      double cost = 0;
    };
    std::vector<Sums> sums(n);
    detail::for_each_link(n, [&](int l) {
      if (!samples.used[l]) return;
      const std::vector<int>& dofs = kin.link_dofs(l);
      const int k = static_cast<int>(dofs.size());
      Sums s{Eigen::MatrixXd::Zero(k, k), Eigen::VectorXd::Zero(k), 0.0};
      Eigen::RowVectorXd J(k);
      detail::EdgeResiduals::Residual e;
      for (size_t pi = 0; pi < samples.points[l].size(); ++pi) {
        const Eigen::Vector3d xw = T[l] * samples.points[l][pi].cast<double>();
        if (!residuals.at(xw, samples.normals[l][pi], e, s.cost)) continue;
        for (int c = 0; c < k; ++c) J[c] = e.J.dot(m[dofs[c]].velocity(xw));
        s.H.noalias() += e.w * J.transpose() * J;
        s.g.noalias() += e.w * e.d * J.transpose();
      }
      sums[l] = std::move(s);
    });
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(nd, nd);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(nd);
    double cost = 0;
    for (int l = 0; l < n; ++l) {
      if (!samples.used[l]) continue;
      const std::vector<int>& dofs = kin.link_dofs(l);
      for (size_t a = 0; a < dofs.size(); ++a) {
        g[dofs[a]] += sums[l].g[a];
        for (size_t b = 0; b < dofs.size(); ++b) H(dofs[a], dofs[b]) += sums[l].H(a, b);
      }
      cost += sums[l].cost;
    }
    // Prior: a joint's motion from its start costs like the motion it gives the links it carries.
    for (int d = 0; d < nd; ++d) {
      const double w = params.joint_prior_px * 1000.0 * lever[d];
      H(d, d) += w * w;
      g[d] += w * w * (q[d] - start[d]);
      cost += w * w * (q[d] - start[d]) * (q[d] - start[d]);
    }
    if (it == 0) res.cost_before = cost;
    res.cost_after = cost;
    Eigen::VectorXd step = -(H + 1e-9 * Eigen::MatrixXd::Identity(nd, nd)).ldlt().solve(g);
    if (!step.allFinite()) break;
    // The largest motion a step gives any link, in degrees of the cone model's rotations.
    double max_deg = 0;
    for (int d = 0; d < nd; ++d) {
      const double deg = kin.dof(d).type == JointType::Prismatic ? std::abs(step[d]) / lever[d] : std::abs(step[d]);
      max_deg = std::max(max_deg, deg * 180.0 / M_PI);
    }
    if (max_deg > params.max_step_deg) step *= params.max_step_deg / max_deg;
    q = kin.clamp(q + step);
    F = kin.frame_poses(T_world_root, q);
    T = kin.link_poses_of_frames(F);
    res.iterations = it + 1;
    if (max_deg < 1e-3) break;
  }
  T_world_link = T;
  detail::collect_samples(engine, T_cam_world, T, params, occlusion, occlusion_margin_m, samples);
  detail::score_fit(engine, T_cam_world, D, T, samples, params, res);
  return res;
}

}  // namespace linktrack
