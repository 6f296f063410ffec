// Cooperative refinement: the energy of refine.h with its analytic gradient,
// the joint-limit constraints, and the NLopt SLSQP run.
#include "linktrack/refine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <nlopt.h>

#include "linktrack/error.h"
#include "linktrack/topology.h"

namespace linktrack {

namespace {

constexpr double kEps = 0.1;      // Charbonnier smoothing, in length units
constexpr double kMinDepth = 1e-4;  // points nearer than this (metres) to the camera plane give no evidence

Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

// Left Jacobian of SO(3): exp(w + dw) = exp(J_l(w) dw) exp(w) to first order,
// so d(exp(w) r)/dw = -[exp(w) r]x J_l(w).
Eigen::Matrix3d left_jacobian(const Eigen::Vector3d& w) {
  const double t2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  if (t2 < 1e-10) return Eigen::Matrix3d::Identity() + 0.5 * W + (1.0 / 6.0) * W * W;
  const double t = std::sqrt(t2);
  return Eigen::Matrix3d::Identity() + (1 - std::cos(t)) / t2 * W + (t - std::sin(t)) / (t2 * t) * W * W;
}

}  // namespace

struct RefineProblem::Impl {
  int n = 0;
  RefineParams p;
  double u = 1e-3;
  std::vector<double> rot_scale;          // radians per rotation unit: u / (half the link length)
  std::vector<Eigen::Vector3d> C0;        // pivots (link centres), world, at the estimate
  std::vector<Eigen::Matrix3d> R0;        // rotations at the estimate
  std::vector<Eigen::Vector3d> prox0, dist0, axis0;  // proximal/distal minus pivot, axis: world, at the estimate
  struct JointTerm {
    int parent, child;
    double cos_max;
  };
  std::vector<JointTerm> joints;
  std::vector<int> limited;  // indices into joints of those with a limit below 180 degrees
  int base = 0;
  Eigen::Vector3d mount = Eigen::Vector3d::Zero();
  // Image evidence.
  Eigen::Matrix3d R_cw = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_cw = Eigen::Vector3d::Zero();
  double fx = 1, fy = 1, skew = 0, cx = 0, cy = 0;
  int W = 0, H = 0;
  cv::Mat distance;
  std::vector<std::vector<Eigen::Vector3d>> points;  // per link: model point minus pivot, world, at the estimate
  std::vector<double> image_weight;                  // gamma / N for tracked links, 0 otherwise

  struct LinkState {
    Eigen::Vector3d w, v;
    Eigen::Matrix3d R, Jl;
  };
  std::vector<LinkState> state(const Eigen::VectorXd& x) const {
    std::vector<LinkState> s(n);
    for (int i = 0; i < n; ++i) {
      s[i].w = rot_scale[i] * x.segment<3>(6 * i);
      s[i].v = u * x.segment<3>(6 * i + 3);
      s[i].R = exp_so3(s[i].w);
      s[i].Jl = left_jacobian(s[i].w);
    }
    return s;
  }

  // Bilinear distance at (px, py) with its exact derivative; outside the
  // image the coordinate is held at the border (no pull along it).
  double lookup(double px, double py, double& dx, double& dy) const {
    bool hold_x = false, hold_y = false;
    if (px < 0) px = 0, hold_x = true;
    if (px > W - 1) px = W - 1, hold_x = true;
    if (py < 0) py = 0, hold_y = true;
    if (py > H - 1) py = H - 1, hold_y = true;
    const int x0 = std::min(static_cast<int>(px), W - 2 < 0 ? 0 : W - 2);
    const int y0 = std::min(static_cast<int>(py), H - 2 < 0 ? 0 : H - 2);
    const int x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
    const double ax = px - x0, ay = py - y0;
    const float* r0 = distance.ptr<float>(y0);
    const float* r1 = distance.ptr<float>(y1);
    const double d00 = r0[x0], d10 = r0[x1], d01 = r1[x0], d11 = r1[x1];
    dx = hold_x ? 0.0 : (1 - ay) * (d10 - d00) + ay * (d11 - d01);
    dy = hold_y ? 0.0 : (1 - ax) * (d01 - d00) + ax * (d11 - d10);
    return (1 - ay) * ((1 - ax) * d00 + ax * d10) + ay * ((1 - ax) * d01 + ax * d11);
  }

  // Robust distance psi and its slope.
  double psi(double d, double& slope) const {
    const double L = p.inlier_px;
    if (d >= L) {
      slope = 0;
      return 0.5 * L;
    }
    slope = 1 - d / L;
    return d - d * d / (2 * L);
  }

  // Mean truncated chamfer (as the engine scores) of link i at state s.
  double chamfer(int i, const LinkState& s) const {
    if (points[i].empty()) return 0;
    double sum = 0, dx, dy;
    const Eigen::Matrix3d M = R_cw * s.R;
    const Eigen::Vector3d c = R_cw * (C0[i] + s.v) + t_cw;
    for (const auto& r0 : points[i]) {
      const Eigen::Vector3d pc = M * r0 + c;
      if (pc.z() < kMinDepth) {
        sum += p.inlier_px;
        continue;
      }
      const double X = pc.x() / pc.z(), Y = pc.y() / pc.z();
      sum += std::min(lookup(fx * X + skew * Y + cx, fy * Y + cy, dx, dy), p.inlier_px);
    }
    return sum / points[i].size();
  }

  double energy(const Eigen::VectorXd& x, Eigen::VectorXd* grad) const {
    const auto s = state(x);
    // Gradient accumulators in physical units: dE/dv (per metre) and the
    // sum of r x g (to be multiplied by J_l^T) per link.
    std::vector<Eigen::Vector3d> gv(n, Eigen::Vector3d::Zero()), gw(n, Eigen::Vector3d::Zero());
    double E = 0;
    auto pull = [&](int i, const Eigen::Vector3d& r, const Eigen::Vector3d& g) {
      gv[i] += g;
      gw[i] += r.cross(g);
    };
    // Joint gaps and the mount.
    for (const JointTerm& j : joints) {
      const Eigen::Vector3d rq = s[j.parent].R * dist0[j.parent], rp = s[j.child].R * prox0[j.child];
      const Eigen::Vector3d diff = (C0[j.parent] + s[j.parent].v + rq) - (C0[j.child] + s[j.child].v + rp);
      const double sd = diff.norm() / u, root = std::sqrt(sd * sd + kEps * kEps);
      E += p.alpha * (root - kEps);
      if (grad) {
        const Eigen::Vector3d g = p.alpha / (u * u * root) * diff;
        pull(j.parent, rq, g);
        pull(j.child, rp, -g);
      }
    }
    {
      const Eigen::Vector3d rp = s[base].R * prox0[base];
      const Eigen::Vector3d diff = C0[base] + s[base].v + rp - mount;
      const double sd = diff.norm() / u, root = std::sqrt(sd * sd + kEps * kEps);
      E += p.alpha * (root - kEps);
      if (grad) pull(base, rp, p.alpha / (u * u * root) * diff);
    }
    // Image evidence, accumulated in the camera frame (a rotation keeps cross products).
    for (int i = 0; i < n; ++i) {
      if (image_weight[i] == 0) continue;
      const Eigen::Matrix3d M = R_cw * s[i].R;
      const Eigen::Vector3d c = R_cw * (C0[i] + s[i].v) + t_cw;
      Eigen::Vector3d Gv = Eigen::Vector3d::Zero(), Gw = Eigen::Vector3d::Zero();
      double sum = 0;
      for (const auto& r0 : points[i]) {
        const Eigen::Vector3d rc = M * r0, pc = rc + c;
        if (pc.z() < kMinDepth) {
          sum += 0.5 * p.inlier_px;
          continue;
        }
        const double iz = 1.0 / pc.z(), X = pc.x() * iz, Y = pc.y() * iz;
        double dx, dy, slope;
        const double d = lookup(fx * X + skew * Y + cx, fy * Y + cy, dx, dy);
        sum += psi(d, slope);
        if (!grad || slope == 0) continue;
        // d(px)/d(pc) = [fx, skew, -(fx X + skew Y)] / z, d(py)/d(pc) = [0, fy, -fy Y] / z.
        const double a = slope * dx, b = slope * dy;
        const Eigen::Vector3d gc(a * fx * iz, (a * skew + b * fy) * iz, -(a * (fx * X + skew * Y) + b * fy * Y) * iz);
        Gv += gc;
        Gw += rc.cross(gc);
      }
      E += image_weight[i] * sum;
      if (grad) {
        gv[i] += image_weight[i] * (R_cw.transpose() * Gv);
        gw[i] += image_weight[i] * (R_cw.transpose() * Gw);
      }
    }
    // Motion, directly in the scaled increments.
    for (int i = 0; i < n; ++i) {
      const Eigen::Matrix<double, 6, 1> xi = x.segment<6>(6 * i);
      const double root = std::sqrt(xi.squaredNorm() + kEps * kEps);
      E += p.beta * (root - kEps);
      if (grad) {
        grad->segment<3>(6 * i) = rot_scale[i] * (s[i].Jl.transpose() * gw[i]) + p.beta / root * xi.head<3>();
        grad->segment<3>(6 * i + 3) = u * gv[i] + p.beta / root * xi.tail<3>();
      }
    }
    return E;
  }

  Eigen::VectorXd constraints(const Eigen::VectorXd& x, Eigen::MatrixXd* jac) const {
    const auto s = state(x);
    Eigen::VectorXd c(limited.size());
    if (jac) *jac = Eigen::MatrixXd::Zero(limited.size(), 6 * n);
    for (size_t k = 0; k < limited.size(); ++k) {
      const JointTerm& j = joints[limited[k]];
      const Eigen::Vector3d a = s[j.parent].R * axis0[j.parent], b = s[j.child].R * axis0[j.child];
      c[k] = j.cos_max - a.dot(b);
      if (jac) {
        // d(a . b)/dw_parent = J_l^T (a x b), and the same for the child with the roles swapped.
        const Eigen::Vector3d gp = s[j.parent].Jl.transpose() * a.cross(b);
        jac->block<1, 3>(k, 6 * j.parent) = -rot_scale[j.parent] * gp.transpose();
        jac->block<1, 3>(k, 6 * j.child) = -rot_scale[j.child] * (s[j.child].Jl.transpose() * b.cross(a)).transpose();
      }
    }
    return c;
  }

  std::vector<Pose> poses(const Eigen::VectorXd& x, const std::vector<Link>& links) const {
    const auto s = state(x);
    std::vector<Pose> T(n);
    for (int i = 0; i < n; ++i) {
      // The link frame's origin moves like any point: C0 + v + R (origin0 - C0).
      const Eigen::Matrix3d R = s[i].R * R0[i];
      const Eigen::Vector3d centre_link = 0.5 * (links[i].proximal + links[i].distal);
      T[i].setIdentity();
      T[i].linear() = R;
      T[i].translation() = C0[i] + s[i].v - R * centre_link;
    }
    return T;
  }

  std::vector<Link> links;
};

namespace {

void check_params(const RefineParams& p) {
  auto bad = [](const std::string& f, const std::string& why) { throw FormatError("RefineParams." + f + ": " + why); };
  if (!(p.alpha >= 0) || !std::isfinite(p.alpha)) bad("alpha", "must be >= 0");
  if (!(p.beta >= 0) || !std::isfinite(p.beta)) bad("beta", "must be >= 0");
  if (!(p.gamma >= 0) || !std::isfinite(p.gamma)) bad("gamma", "must be >= 0");
  if (!(p.inlier_px > 0) || !std::isfinite(p.inlier_px)) bad("inlier_px", "must be positive");
  if (p.max_evaluations < 0) bad("max_evaluations", "must be >= 0");
  if (!(p.time_budget_ms >= 0)) bad("time_budget_ms", "must be >= 0 (0 = no limit)");
  if (!(p.length_unit_m > 0) || !std::isfinite(p.length_unit_m)) bad("length_unit_m", "must be positive");
  if (!(p.max_step > 0)) bad("max_step", "must be positive");
  if (p.max_points < 0) bad("max_points", "must be >= 0 (0 = all)");
  if (!(p.consistent_gap_m >= 0) || !std::isfinite(p.consistent_gap_m)) bad("consistent_gap_m", "must be >= 0");
}

}  // namespace

RefineProblem::RefineProblem(const Arm& arm, const Camera& pinhole, const Pose& T_world_cam, const cv::Mat& distance,
                             const std::vector<RefineLinkInput>& links, const std::vector<Pose>& T,
                             const RefineParams& params)
    : impl_(std::make_unique<Impl>()) {
  check_params(params);
  const int n = arm.num_links();
  if (static_cast<int>(links.size()) != n)
    throw FormatError("refine_arm: links has " + std::to_string(links.size()) + " entries, the arm has " +
                      std::to_string(n) + " links");
  if (static_cast<int>(T.size()) != n)
    throw FormatError("refine_arm: T_world_link has " + std::to_string(T.size()) + " entries, the arm has " +
                      std::to_string(n) + " links");
  bool any_image = false;
  for (const auto& l : links) any_image = any_image || (l.tracked && !l.model_points.empty());
  if (any_image) {
    if (pinhole.has_distortion())
      throw FormatError("refine_arm: pinhole: the camera has distortion; pass the undistorted camera the distance "
                        "image obeys (EdgeExtractor::pinhole())");
    if (distance.type() != CV_32FC1)
      throw FormatError("refine_arm: distance: expected a float32 image with one channel");
    if (distance.cols != pinhole.width() || distance.rows != pinhole.height())
      throw FormatError("refine_arm: distance: the image is " + std::to_string(distance.cols) + "x" +
                        std::to_string(distance.rows) + ", the camera is " + std::to_string(pinhole.width()) + "x" +
                        std::to_string(pinhole.height()));
    if (distance.cols < 2 || distance.rows < 2) throw FormatError("refine_arm: distance: the image is too small");
  }

  Impl& m = *impl_;
  m.n = n;
  m.p = params;
  m.u = params.length_unit_m;
  m.links = arm.links();
  m.base = arm.base_link();
  m.mount = arm.base_world();
  for (int i = 0; i < n; ++i) {
    const Link& l = arm.links()[i];
    const Eigen::Vector3d centre = 0.5 * (l.proximal + l.distal);
    m.C0.push_back(T[i] * centre);
    m.R0.push_back(T[i].linear());
    m.prox0.push_back(T[i].linear() * (l.proximal - centre));
    m.dist0.push_back(T[i].linear() * (l.distal - centre));
    m.axis0.push_back(T[i].linear() * l.axis());
    m.rot_scale.push_back(m.u / std::max(0.5 * l.length(), 1e-6));
  }
  for (const Joint& j : arm.joints()) {
    m.joints.push_back({j.parent, j.child, std::cos(j.max_bend_deg * M_PI / 180.0)});
    if (params.joint_limits && j.max_bend_deg < 180.0) m.limited.push_back(static_cast<int>(m.joints.size()) - 1);
  }
  const Pose T_cw = T_world_cam.inverse();
  m.R_cw = T_cw.linear();
  m.t_cw = T_cw.translation();
  m.fx = pinhole.fx(), m.fy = pinhole.fy(), m.skew = pinhole.K()(0, 1), m.cx = pinhole.cx(), m.cy = pinhole.cy();
  m.W = pinhole.width(), m.H = pinhole.height();
  m.distance = distance;
  m.points.resize(n);
  m.image_weight.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    if (!links[i].tracked || links[i].model_points.empty()) continue;
    const Eigen::Vector3d centre = 0.5 * (arm.links()[i].proximal + arm.links()[i].distal);
    const auto& all = links[i].model_points;
    const size_t keep =
        params.max_points > 0 ? std::min(all.size(), static_cast<size_t>(params.max_points)) : all.size();
    for (size_t k = 0; k < keep; ++k) {
      const Eigen::Vector3f& q = all[k * all.size() / keep];  // evenly along the template's order
      m.points[i].push_back(T[i].linear() * (q.cast<double>() - centre));
    }
    m.image_weight[i] = params.gamma / m.points[i].size();
  }
}

RefineProblem::~RefineProblem() = default;
RefineProblem::RefineProblem(RefineProblem&&) noexcept = default;
RefineProblem& RefineProblem::operator=(RefineProblem&&) noexcept = default;

int RefineProblem::dimension() const { return 6 * impl_->n; }
double RefineProblem::energy(const Eigen::VectorXd& x, Eigen::VectorXd* g) const {
  if (g) g->resize(dimension());
  return impl_->energy(x, g);
}
Eigen::VectorXd RefineProblem::constraints(const Eigen::VectorXd& x, Eigen::MatrixXd* jac) const {
  return impl_->constraints(x, jac);
}
std::vector<Pose> RefineProblem::poses(const Eigen::VectorXd& x) const { return impl_->poses(x, impl_->links); }
Eigen::VectorXd RefineProblem::increments(const std::vector<Pose>& T) const {
  const Impl& m = *impl_;
  if (static_cast<int>(T.size()) != m.n)
    throw FormatError("RefineProblem.increments: " + std::to_string(T.size()) + " poses for " +
                      std::to_string(m.n) + " links");
  Eigen::VectorXd x(6 * m.n);
  for (int i = 0; i < m.n; ++i) {
    const Eigen::Vector3d centre = 0.5 * (m.links[i].proximal + m.links[i].distal);
    x.segment<3>(6 * i) = log_so3(T[i].linear() * m.R0[i].transpose()) / m.rot_scale[i];
    x.segment<3>(6 * i + 3) = (T[i] * centre - m.C0[i]) / m.u;
  }
  return x;
}
std::vector<double> RefineProblem::image_scores(const Eigen::VectorXd& x) const {
  const auto s = impl_->state(x);
  std::vector<double> out(impl_->n, 0.0);
  for (int i = 0; i < impl_->n; ++i)
    if (impl_->image_weight[i] > 0 || !impl_->points[i].empty()) out[i] = impl_->chamfer(i, s[i]);
  return out;
}

namespace {

// Constraint values are cosines: 1e-9 is a bend excess of about 1e-7 degrees.
constexpr double kFeasible = 1e-9;

double max_violation(const Eigen::VectorXd& c) { return c.size() ? std::max(0.0, c.maxCoeff()) : 0.0; }

// What the callbacks share. The best point seen is kept because a run cut
// short by the budget may stop in the middle of a line search, on a point
// worse than ones it has already visited.
struct RunData {
  const RefineProblem* problem;
  Eigen::VectorXd g;
  Eigen::MatrixXd J;
  int evaluations = 0;
  Eigen::VectorXd best_x;
  double best_E = std::numeric_limits<double>::infinity(), best_v = std::numeric_limits<double>::infinity();

  // Feasible points by energy; among infeasible ones, the least violation.
  void offer(const Eigen::Map<const Eigen::VectorXd>& x, double E) {
    if (!std::isfinite(E)) return;
    const double v = max_violation(problem->constraints(x));
    const bool feasible = v <= kFeasible, best_feasible = best_v <= kFeasible;
    const bool better = feasible ? (!best_feasible || E < best_E)
                                 : (!best_feasible && (v < best_v || (v == best_v && E < best_E)));
    if (better) best_x = x, best_E = E, best_v = v;
  }
};

double nlopt_energy(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<RunData*>(data);
  ++d->evaluations;
  Eigen::Map<const Eigen::VectorXd> xv(x, n);
  const double E = d->problem->energy(xv, grad ? &d->g : nullptr);
  if (grad) std::copy(d->g.data(), d->g.data() + n, grad);
  d->offer(xv, E);
  return E;
}

void nlopt_constraints(unsigned m, double* result, unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<RunData*>(data);
  Eigen::Map<const Eigen::VectorXd> xv(x, n);
  const Eigen::VectorXd c = d->problem->constraints(xv, grad ? &d->J : nullptr);
  std::copy(c.data(), c.data() + m, result);
  if (grad)  // NLopt wants grad[i * n + j] = dc_i / dx_j (row-major)
    for (unsigned i = 0; i < m; ++i)
      for (unsigned j = 0; j < n; ++j) grad[i * n + j] = d->J(i, j);
}

const char* stop_text(nlopt_result r) {
  switch (r) {
    case NLOPT_SUCCESS: return "success";
    case NLOPT_STOPVAL_REACHED: return "stopval reached";
    case NLOPT_FTOL_REACHED: return "energy tolerance reached";
    case NLOPT_XTOL_REACHED: return "step tolerance reached";
    case NLOPT_MAXEVAL_REACHED: return "max_evaluations reached";
    case NLOPT_MAXTIME_REACHED: return "time_budget_ms reached";
    case NLOPT_ROUNDOFF_LIMITED: return "roundoff limited";
    case NLOPT_FORCED_STOP: return "forced stop";
    case NLOPT_OUT_OF_MEMORY: return "out of memory";
    case NLOPT_INVALID_ARGS: return "invalid arguments";
    default: return "failure";
  }
}

// Frees the optimiser on every path out.
struct OptGuard {
  nlopt_opt opt;
  ~OptGuard() { nlopt_destroy(opt); }
};

}  // namespace

RefineResult refine_arm(const Arm& arm, const Camera& pinhole, const Pose& T_world_cam, const cv::Mat& distance,
                        const std::vector<RefineLinkInput>& links, std::vector<Pose>& T_world_link,
                        const RefineParams& params) {
  const auto t_start = std::chrono::steady_clock::now();
  RefineProblem problem(arm, pinhole, T_world_cam, distance, links, T_world_link, params);
  const int dim = problem.dimension();
  RefineResult r;
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(dim);
  r.gaps_before = joint_gaps(arm, T_world_link);
  r.image_before = problem.image_scores(x0);
  r.cost_before = problem.energy(x0);
  const double violation_before = max_violation(problem.constraints(x0));

  std::vector<double> x(dim, 0.0);
  RunData data{&problem, Eigen::VectorXd(dim), Eigen::MatrixXd(), 0};
  r.stop = "no evaluations allowed";
  double widest_gap = mount_gap(arm, T_world_link);
  for (double g : r.gaps_before) widest_gap = std::max(widest_gap, g);
  const bool consistent = widest_gap <= params.consistent_gap_m && violation_before <= kFeasible;
  if (params.skip_consistent && consistent) r.stop = "consistent";
  else if (params.max_evaluations > 0) {
    OptGuard guard{nlopt_create(NLOPT_LD_SLSQP, static_cast<unsigned>(dim))};
    nlopt_opt opt = guard.opt;
    // Bounds keep SLSQP's first quasi-Newton steps (on an identity Hessian) in a sane range.
    nlopt_set_lower_bounds1(opt, -params.max_step);
    nlopt_set_upper_bounds1(opt, params.max_step);
    nlopt_set_min_objective(opt, nlopt_energy, &data);
    const unsigned m = static_cast<unsigned>(problem.constraints(x0).size());
    std::vector<double> tol(m, kFeasible * 0.1);
    if (m) nlopt_add_inequality_mconstraint(opt, m, nlopt_constraints, &data, tol.data());
    nlopt_set_maxeval(opt, params.max_evaluations);
    if (params.time_budget_ms > 0) nlopt_set_maxtime(opt, params.time_budget_ms * 1e-3);
    nlopt_set_xtol_abs1(opt, 1e-4);  // 0.1 um (of the default unit) per coordinate
    nlopt_set_ftol_abs(opt, 1e-7);
    double f = 0;
    r.stop = stop_text(nlopt_optimize(opt, x.data(), &f));
  }
  r.evaluations = data.evaluations;

  // Take the result only when it is better than the start: lower energy
  // within the limits, or (from an estimate that violates them) closer to them.
  if (data.best_x.size() == dim) std::copy(data.best_x.data(), data.best_x.data() + dim, x.begin());
  const Eigen::Map<const Eigen::VectorXd> xs(x.data(), dim);
  bool take = false;
  double E1 = r.cost_before;
  if (xs.allFinite()) {
    E1 = problem.energy(xs);
    const double v1 = max_violation(problem.constraints(xs));
    if (violation_before > kFeasible)
      take = std::isfinite(E1) && v1 < violation_before;
    else
      take = std::isfinite(E1) && v1 <= kFeasible && E1 <= r.cost_before;
  }
  r.kept_estimate = !take;
  if (take) T_world_link = problem.poses(xs);
  r.cost_after = take ? E1 : r.cost_before;
  r.image_after = take ? problem.image_scores(xs) : r.image_before;
  if (params.joint_limits && enforce_joint_limits(arm, T_world_link) > 0) {
    const Eigen::VectorXd xf = problem.increments(T_world_link);
    r.cost_after = problem.energy(xf);
    r.image_after = problem.image_scores(xf);
  }
  r.gaps_after = joint_gaps(arm, T_world_link);
  const auto bends = joint_bends_deg(arm, T_world_link);
  for (size_t j = 0; j < bends.size(); ++j)
    r.max_bend_excess_deg = std::max(r.max_bend_excess_deg, bends[j] - arm.joints()[j].max_bend_deg);
  r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  return r;
}

}  // namespace linktrack
