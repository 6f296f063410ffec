#include "linktrack/chain_align.h"

#include <Eigen/Cholesky>
#include <cmath>

#include "fit_residuals.h"
#include "linktrack/error.h"

namespace linktrack {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

}  // namespace

std::vector<Pose> close_chain(const Arm& arm, const std::vector<Pose>& T) {
  std::vector<Pose> out = T;
  for (int l : arm.order()) {
    const Link& link = arm.links()[l];
    const int p = arm.parent_link(l);
    const Eigen::Vector3d joint = p < 0 ? arm.base_world() : Eigen::Vector3d(out[p] * arm.links()[p].distal);
    out[l].translation() = joint - out[l].linear() * link.proximal;
  }
  return out;
}

ChainAlignResult align_chain(const TemplateEngine& engine, const Arm& arm, const Pose& T_world_cam,
                             const cv::Mat& D, std::vector<Pose>& T_world_link, const ChainAlignParams& params,
                             const OcclusionImage* occlusion, double occlusion_margin_m, const cv::Mat* edges,
                             const cv::Mat* direction) {
  const int n = arm.num_links();
  if (static_cast<int>(T_world_link.size()) != n)
    throw FormatError("align_chain: " + std::to_string(T_world_link.size()) + " poses for an arm of " +
                      std::to_string(n) + " links");
  const Pose T_cam_world = T_world_cam.inverse();
  const detail::EdgeResiduals residuals(engine.camera(), T_cam_world, D, params, edges, direction, "align_chain");
  ChainAlignResult res;

  // The ancestors of every link, itself first (for the Jacobian).
  std::vector<std::vector<int>> chain(n);
  for (int l = 0; l < n; ++l)
    for (int a = l; a >= 0; a = arm.parent_link(a)) chain[l].push_back(a);

  std::vector<Pose> T = close_chain(arm, T_world_link);
  detail::FitSamples samples;
  // Each link's lever for the prior: a rotation moves its distal end by length * angle.
  std::vector<double> lever(n);
  for (int l = 0; l < n; ++l) lever[l] = std::max(0.01, arm.links()[l].length());

  const int dim = 3 * n;
  Eigen::VectorXd total = Eigen::VectorXd::Zero(dim);  // rotations applied since the start
  for (int it = 0; it < params.iterations; ++it) {
    if (it % std::max(1, params.recontour_every) == 0)
      detail::collect_samples(engine, T_cam_world, T, params, occlusion, occlusion_margin_m, samples);
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(dim, dim);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(dim);
    double cost = 0;
    // Per point, J = [J_self | J_a ...]: J_self = -Jx [R_l (p - proximal)]x
    // (rotating the link itself) and, for an ancestor a, J_a = -Jx S_a with
    // S_a = [R_a (distal_a - proximal_a)]x the same for every point of l.
    // So the sums below are all the points contribute; the blocks of H
    // follow from them at the end, whatever the depth of the chain. The
    // sums are per link, in parallel; H and g are assembled in link order.
    struct Sums {
      Eigen::Matrix3d Q, P, M;
      Eigen::Vector3d r0, r;
      double cost;
    };
    std::vector<Sums> sums(n);
    detail::for_each_link(n, [&](int l) {
      if (!samples.used[l]) return;
      const Link& link = arm.links()[l];
      Eigen::Matrix3d Q = Eigen::Matrix3d::Zero(), P = Eigen::Matrix3d::Zero(), M = Eigen::Matrix3d::Zero();
      Eigen::Vector3d r0 = Eigen::Vector3d::Zero(), r = Eigen::Vector3d::Zero();
      double cost = 0;
      detail::EdgeResiduals::Residual e;
      for (size_t pi = 0; pi < samples.points[l].size(); ++pi) {
        const Eigen::Vector3f& pm = samples.points[l][pi];
        if (!residuals.at(T[l] * pm.cast<double>(), samples.normals[l][pi], e, cost)) continue;
        const Eigen::RowVector3d& Jx = e.J;
        const Eigen::RowVector3d J0 = -Jx * skew(T[l].linear() * (pm.cast<double>() - link.proximal));
        Q += e.w * J0.transpose() * J0;
        P += e.w * J0.transpose() * Jx;
        M += e.w * Jx.transpose() * Jx;
        r0 += e.w * e.d * J0.transpose();
        r += e.w * e.d * Jx.transpose();
      }
      sums[l] = {Q, P, M, r0, r, cost};
    });
    for (int l = 0; l < n; ++l) {
      if (!samples.used[l]) continue;
      const auto& [Q, P, M, r0, r, link_cost] = sums[l];
      cost += link_cost;
      const auto& anc = chain[l];
      std::vector<Eigen::Matrix3d> S(anc.size());
      for (size_t k = 1; k < anc.size(); ++k) {
        const Link& la = arm.links()[anc[k]];
        S[k] = skew(T[anc[k]].linear() * (la.distal - la.proximal));
      }
      H.block<3, 3>(3 * l, 3 * l) += Q;
      g.segment<3>(3 * l) += r0;
      for (size_t k = 1; k < anc.size(); ++k) {
        const int a = anc[k];
        const Eigen::Matrix3d Hsa = -P * S[k];
        H.block<3, 3>(3 * l, 3 * a) += Hsa;
        H.block<3, 3>(3 * a, 3 * l) += Hsa.transpose();
        g.segment<3>(3 * a) += -S[k].transpose() * r;
        for (size_t i = 1; i < anc.size(); ++i)
          H.block<3, 3>(3 * anc[i], 3 * a) += S[i].transpose() * M * S[k];
      }
    }
    // Prior: each rotation from its start costs like moving the link's end,
    // its roll (about the link's own axis) roll_prior_scale times more.
    for (int l = 0; l < n; ++l) {
      const Eigen::Vector3d axis = (T[l].linear() * (arm.links()[l].distal - arm.links()[l].proximal)).normalized();
      const double w = params.prior_px * 1000.0 * lever[l];
      Eigen::Matrix3d P = w * w * (Eigen::Matrix3d::Identity() +
                                   (params.roll_prior_scale * params.roll_prior_scale - 1.0) * axis * axis.transpose());
      H.block<3, 3>(3 * l, 3 * l) += P;
      g.segment<3>(3 * l) += P * total.segment<3>(3 * l);
      cost += total.segment<3>(3 * l).dot(P * total.segment<3>(3 * l));
    }
    if (it == 0) res.cost_before = cost;
    res.cost_after = cost;
    Eigen::VectorXd step = -(H + 1e-9 * Eigen::MatrixXd::Identity(dim, dim)).ldlt().solve(g);
    const double max_rot = step.cwiseAbs().maxCoeff() * 180.0 / M_PI;
    if (max_rot > params.max_step_deg) step *= params.max_step_deg / max_rot;
    for (int l = 0; l < n; ++l) T[l].linear() = exp_so3(step.segment<3>(3 * l)) * T[l].linear();
    T = close_chain(arm, T);
    total += step;
    res.iterations = it + 1;
    if (max_rot < 1e-3) break;
  }
  T_world_link = T;
  // The fit's own evidence at the result, as the engine would score it.
  detail::collect_samples(engine, T_cam_world, T, params, occlusion, occlusion_margin_m, samples);
  detail::score_fit(engine, T_cam_world, D, T, samples, params, res);
  return res;
}

}  // namespace linktrack
