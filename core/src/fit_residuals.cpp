#include "fit_residuals.h"

#include <cmath>
#include <functional>

#include <opencv2/core/utility.hpp>

#include "distance_lookup.h"
#include "linktrack/error.h"

namespace linktrack::detail {

namespace {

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

void for_each_link(int n, const std::function<void(int)>& f) {
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& r) {
    for (int l = r.start; l < r.end; ++l) f(l);
  });
}

void collect_samples(const TemplateEngine& engine, const Pose& T_cam_world, const std::vector<Pose>& T,
                     const ChainAlignParams& params, const OcclusionImage* occlusion, double occlusion_margin_m,
                     FitSamples& out) {
  const int n = static_cast<int>(T.size());
  const Camera& cam = engine.camera();
  out.points.resize(n);
  out.normals.resize(n);
  out.used.resize(n);
  for_each_link(n, [&](int l) {
    auto s = engine.make_template(l, T_cam_world * T[l]);
    const int inside = samples_inside(s, cam.width(), cam.height());
    out.points[l].clear();
    out.normals[l].clear();
    out.used[l] = !s.empty() && inside >= params.min_in_image * static_cast<double>(s.size());
    if (!out.used[l]) return;
    const size_t stride = params.max_points > 0 ? std::max<size_t>(1, s.size() / params.max_points) : 1;
    for (size_t i = 0; i < s.size(); i += stride) {
      if (occlusion) {
        const int x = static_cast<int>(std::floor(s[i].px.x() + 0.5f)), y = static_cast<int>(std::floor(s[i].px.y() + 0.5f));
        if (x >= 0 && y >= 0 && x < occlusion->label.cols && y < occlusion->label.rows) {
          const int lab = occlusion->label.at<int>(y, x);
          if (lab >= 0 && lab != l && occlusion->depth.at<float>(y, x) < s[i].depth - occlusion_margin_m) continue;
        }
      }
      out.points[l].push_back(s[i].model);
      out.normals[l].push_back(Eigen::Vector2f(-s[i].dir.y(), s[i].dir.x()));
    }
  });
}

EdgeResiduals::EdgeResiduals(const Camera& camera, const Pose& T_cam_world, const cv::Mat& D, const ChainAlignParams& params,
                             const cv::Mat* edges, const cv::Mat* direction, const char* who)
    : cam_(camera), T_cam_world_(T_cam_world), D_(D), p_(params), edges_(edges), direction_(direction) {
  if (!(params.search_deg > 0 && params.search_deg <= 90))
    throw FormatError(std::string(who) + ": search_deg must be in (0, 90] degrees");
  search_ = params.edge_search && edges && direction && !edges->empty() && !direction->empty();
  if (search_ && (edges->size() != D.size() || edges->type() != CV_8U || direction->size() != D.size() ||
                  direction->type() != CV_32FC2))
    throw FormatError(std::string(who) + ": the edge search needs CV_8U edges and CV_32FC2 directions of the distance image's size");
  max_dot_ = std::sin(params.search_deg * M_PI / 180.0);
}

bool EdgeResiduals::at(const Eigen::Vector3d& xw, const Eigen::Vector2f& normal, Residual& r, double& cost) const {
  const double fx = cam_.fx(), fy = cam_.fy(), cx = cam_.cx(), cy = cam_.cy(), sk = cam_.K()(0, 1);
  const Eigen::Vector3d xc = T_cam_world_ * xw;
  if (xc.z() <= 1e-3) return false;
  const double iz = 1.0 / xc.z();
  const double u = fx * xc.x() * iz + sk * xc.y() * iz + cx, v = fy * xc.y() * iz + cy;
  double d;
  Eigen::Vector2d grad;
  const double L = p_.inlier_px;
  if (search_) {
    // Residual: the signed distance along the normal to the edge found; its gradient -n.
    if (!(u >= 0 && v >= 0 && u <= D_.cols - 1 && v <= D_.rows - 1)) return false;
    const Eigen::Vector2d nrm = normal.cast<double>();
    Eigen::Vector2d e;
    if (!search_edge(*edges_, *direction_, u, v, nrm, L, max_dot_, e)) {
      cost += L * L;
      return false;
    }
    d = nrm.dot(e - Eigen::Vector2d(u, v));
    grad = -nrm;
  } else if (!bilinear_distance(D_, u, v, d, grad)) {
    return false;
  }
  if (std::abs(d) >= L) {
    cost += L * L;
    return false;
  }
  const double q = 1.0 - (d / L) * (d / L);
  double w = q * q;
  if (!search_ && p_.orientation_power > 0 && d > 1.0 && grad.norm() > 1e-6) {
    const double c = std::abs(normal.cast<double>().dot(grad) / grad.norm());
    w *= std::pow(c, p_.orientation_power);
  }
  cost += d * d;
  Eigen::Matrix<double, 2, 3> Jp;
  Jp << fx * iz, sk * iz, -(fx * xc.x() + sk * xc.y()) * iz * iz, 0, fy * iz, -fy * xc.y() * iz * iz;
  r.d = d;
  r.w = w;
  r.J = grad.transpose() * Jp * T_cam_world_.linear();
  return true;
}

void score_fit(const TemplateEngine& engine, const Pose& T_cam_world, const cv::Mat& D, const std::vector<Pose>& T,
               const FitSamples& samples, const ChainAlignParams& params, ChainAlignResult& res) {
  const Camera& cam = engine.camera();
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy(), sk = cam.K()(0, 1);
  const int n = static_cast<int>(T.size());
  res.used.assign(samples.used.begin(), samples.used.end());
  res.link_scores.assign(n, params.inlier_px);
  res.image_score = 0;
  for (int l = 0; l < n; ++l) {
    if (!res.used[l]) {
      res.image_score += params.inlier_px;  // unseen counts as worst, so fits with different used sets compare
      continue;
    }
    double sum = 0;
    int count = 0;
    for (const Eigen::Vector3f& pm : samples.points[l]) {
      const Eigen::Vector3d xc = T_cam_world * (T[l] * pm.cast<double>());
      if (xc.z() <= 1e-3) continue;
      const double u = fx * xc.x() / xc.z() + sk * xc.y() / xc.z() + cx, v = fy * xc.y() / xc.z() + cy;
      double d;
      Eigen::Vector2d grad;
      if (!bilinear_distance(D, u, v, d, grad)) continue;
      sum += std::min(d, params.inlier_px);
      ++count;
    }
    res.link_scores[l] = count ? sum / count : params.inlier_px;
    res.image_score += res.link_scores[l];
  }
}

}  // namespace linktrack::detail
