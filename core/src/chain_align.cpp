#include "linktrack/chain_align.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <functional>

#include <opencv2/core/utility.hpp>

#include "distance_lookup.h"
#include "linktrack/error.h"

namespace linktrack {

namespace {


Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// The edge pixel nearest to (u, v) along the unit normal n, within reach
// pixels, whose tangent (direction image) has |t . n| <= max_dot; its centre in e.
bool search_edge(const cv::Mat& edges, const cv::Mat& direction, double u, double v, const Eigen::Vector2d& n,
                 double reach, double max_dot, Eigen::Vector2d& e) {
  // Half-pixel steps, so that a diagonal edge one pixel thick is not stepped over.
  for (double t = 0; t <= reach; t += 0.5) {
    for (const double s : {t, -t}) {
      const int x = static_cast<int>(std::floor(u + s * n.x() + 0.5)), y = static_cast<int>(std::floor(v + s * n.y() + 0.5));
      if (x >= 0 && y >= 0 && x < edges.cols && y < edges.rows && edges.at<uint8_t>(y, x)) {
        const cv::Vec2f tg = direction.at<cv::Vec2f>(y, x);
        if (std::abs(tg[0] * n.x() + tg[1] * n.y()) <= max_dot) {
          e = Eigen::Vector2d(x, y);
          return true;
        }
      }
      if (t == 0) break;  // one pixel at the start
    }
  }
  return false;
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
  const Camera& cam = engine.camera();
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy(), sk = cam.K()(0, 1);
  const Pose T_cam_world = T_world_cam.inverse();
  const Eigen::Matrix3d Rcw = T_cam_world.linear();
  ChainAlignResult res;

  // The ancestors of every link, itself first (for the Jacobian).
  std::vector<std::vector<int>> chain(n);
  for (int l = 0; l < n; ++l)
    for (int a = l; a >= 0; a = arm.parent_link(a)) chain[l].push_back(a);

  std::vector<Pose> T = close_chain(arm, T_world_link);
  const std::vector<Pose> start = T;
  std::vector<std::vector<Eigen::Vector3f>> points(n);
  std::vector<std::vector<Eigen::Vector2f>> normals(n);  // image normal of the contour at each point
  std::vector<char> used(n, 0);  // (not vector<bool>: the links are filled in parallel)
  // The links one by one on the threads; each writes its own entries only.
  auto per_link = [n](const std::function<void(int)>& f) {
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& r) {
      for (int l = r.start; l < r.end; ++l) f(l);
    });
  };
  auto recontour = [&]() {
    per_link([&](int l) {
      auto s = engine.make_template(l, T_cam_world * T[l]);
      const int inside = samples_inside(s, cam.width(), cam.height());
      points[l].clear();
      normals[l].clear();
      used[l] = !s.empty() && inside >= params.min_in_image * static_cast<double>(s.size());
      if (!used[l]) return;
      const size_t stride = params.max_points > 0 ? std::max<size_t>(1, s.size() / params.max_points) : 1;
      for (size_t i = 0; i < s.size(); i += stride) {
        if (occlusion) {
          const int x = static_cast<int>(std::floor(s[i].px.x() + 0.5f)), y = static_cast<int>(std::floor(s[i].px.y() + 0.5f));
          if (x >= 0 && y >= 0 && x < occlusion->label.cols && y < occlusion->label.rows) {
            const int lab = occlusion->label.at<int>(y, x);
            if (lab >= 0 && lab != l && occlusion->depth.at<float>(y, x) < s[i].depth - occlusion_margin_m) continue;
          }
        }
        points[l].push_back(s[i].model);
        normals[l].push_back(Eigen::Vector2f(-s[i].dir.y(), s[i].dir.x()));
      }
    });
  };
  // Each link's lever for the prior: a rotation moves its distal end by length * angle.
  std::vector<double> lever(n);
  for (int l = 0; l < n; ++l) lever[l] = std::max(0.01, arm.links()[l].length());

  if (!(params.search_deg > 0 && params.search_deg <= 90))
    throw FormatError("align_chain: search_deg must be in (0, 90] degrees");
  const bool search = params.edge_search && edges && direction && !edges->empty() && !direction->empty();
  if (search && (edges->size() != D.size() || edges->type() != CV_8U || direction->size() != D.size() ||
                 direction->type() != CV_32FC2))
    throw FormatError("align_chain: the edge search needs CV_8U edges and CV_32FC2 directions of the distance image's size");
  const double max_dot = std::sin(params.search_deg * M_PI / 180.0);
  const int dim = 3 * n;
  Eigen::VectorXd total = Eigen::VectorXd::Zero(dim);  // rotations applied since the start
  for (int it = 0; it < params.iterations; ++it) {
    if (it % std::max(1, params.recontour_every) == 0) recontour();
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
    per_link([&](int l) {
      if (!used[l]) return;
      const Link& link = arm.links()[l];
      Eigen::Matrix3d Q = Eigen::Matrix3d::Zero(), P = Eigen::Matrix3d::Zero(), M = Eigen::Matrix3d::Zero();
      Eigen::Vector3d r0 = Eigen::Vector3d::Zero(), r = Eigen::Vector3d::Zero();
      double cost = 0;
      for (size_t pi = 0; pi < points[l].size(); ++pi) {
        const Eigen::Vector3f& pm = points[l][pi];
        const Eigen::Vector3d xw = T[l] * pm.cast<double>();
        const Eigen::Vector3d xc = T_cam_world * xw;
        if (xc.z() <= 1e-3) continue;
        const double iz = 1.0 / xc.z();
        const double u = fx * xc.x() * iz + sk * xc.y() * iz + cx, v = fy * xc.y() * iz + cy;
        double d;
        Eigen::Vector2d grad;
        if (search) {
          // Residual: the signed distance along the normal to the edge found; its gradient -n.
          if (!(u >= 0 && v >= 0 && u <= D.cols - 1 && v <= D.rows - 1)) continue;
          const Eigen::Vector2d nrm = normals[l][pi].cast<double>();
          Eigen::Vector2d e;
          if (!search_edge(*edges, *direction, u, v, nrm, params.inlier_px, max_dot, e)) {
            cost += params.inlier_px * params.inlier_px;
            continue;
          }
          d = nrm.dot(e - Eigen::Vector2d(u, v));
          grad = -nrm;
        } else if (!detail::bilinear_distance(D, u, v, d, grad)) {
          continue;
        }
        if (std::abs(d) >= params.inlier_px) {
          cost += params.inlier_px * params.inlier_px;
          continue;
        }
        const double q = 1.0 - (d / params.inlier_px) * (d / params.inlier_px);
        double w = q * q;
        if (!search && params.orientation_power > 0 && d > 1.0 && grad.norm() > 1e-6) {
          const double c = std::abs(normals[l][pi].cast<double>().dot(grad) / grad.norm());
          w *= std::pow(c, params.orientation_power);
        }
        cost += d * d;
        Eigen::Matrix<double, 2, 3> Jp;
        Jp << fx * iz, sk * iz, -(fx * xc.x() + sk * xc.y()) * iz * iz, 0, fy * iz, -fy * xc.y() * iz * iz;
        const Eigen::RowVector3d Jx = grad.transpose() * Jp * Rcw;  // d(distance)/d(world point)
        const Eigen::RowVector3d J0 = -Jx * skew(T[l].linear() * (pm.cast<double>() - link.proximal));
        Q += w * J0.transpose() * J0;
        P += w * J0.transpose() * Jx;
        M += w * Jx.transpose() * Jx;
        r0 += w * d * J0.transpose();
        r += w * d * Jx.transpose();
      }
      sums[l] = {Q, P, M, r0, r, cost};
    });
    for (int l = 0; l < n; ++l) {
      if (!used[l]) continue;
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
  recontour();
  res.used.assign(used.begin(), used.end());
  res.link_scores.assign(n, params.inlier_px);
  res.image_score = 0;
  for (int l = 0; l < n; ++l) {
    if (!res.used[l]) {
      res.image_score += params.inlier_px;  // unseen counts as worst, so fits with different used sets compare
      continue;
    }
    double sum = 0;
    int count = 0;
    for (const Eigen::Vector3f& pm : points[l]) {
      const Eigen::Vector3d xc = T_cam_world * (T[l] * pm.cast<double>());
      if (xc.z() <= 1e-3) continue;
      const double u = fx * xc.x() / xc.z() + sk * xc.y() / xc.z() + cx, v = fy * xc.y() / xc.z() + cy;
      double d;
      Eigen::Vector2d grad;
      if (!detail::bilinear_distance(D, u, v, d, grad)) continue;
      sum += std::min(d, params.inlier_px);
      ++count;
    }
    res.link_scores[l] = count ? sum / count : params.inlier_px;
    res.image_score += res.link_scores[l];
  }
  return res;
}

}  // namespace linktrack
