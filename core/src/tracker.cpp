#include "linktrack/tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>

#include <opencv2/imgproc.hpp>

#include "linktrack/error.h"
#include "linktrack/joint_align.h"
#include "linktrack/prediction.h"
#include "linktrack/topology.h"
#include "tracker_internal.h"

namespace linktrack {

using detail::edge_directions;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

EdgeParams with_directions(const TrackerConfig& c) {
  EdgeParams p = c.edges;
  p.directions = c.grid.oriented || c.states.min_oriented_ratio > 0 || c.reacquire.enabled ||
                 (c.alignment.method == Alignment::Chain && c.alignment.chain.edge_search);
  return p;
}

// The edge directions for the grid's oriented matching, when it is on.
const cv::Mat* directions(const EdgeResult& edges, const TrackerConfig& c) {
  return c.grid.oriented ? edge_directions(edges) : nullptr;
}

const TrackerConfig& validated(const TrackerConfig& c) {
  c.validate();
  return c;
}

}  // namespace

cv::Rect Tracker::arm_region(const Pose& T_cam_world, const std::vector<Pose>& T_world_link) const {
  const Camera& cam = engine_.camera();
  const cv::Rect whole(0, 0, cam.width(), cam.height());
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, longest = 0;
  auto project = [&](const Eigen::Vector3d& p_cam, Eigen::Vector2d& px) {
    if (p_cam.z() < 0.01) return false;  // near or behind the camera: it may cover anything
    px = cam.project_pinhole(p_cam);
    return px.allFinite();
  };
  for (int l = 0; l < arm_.num_links(); ++l) {
    const Pose T = T_cam_world * T_world_link[l];
    const Link& link = arm_.links()[l];
    const Eigen::Vector3d lo = link.mesh->bbox_min().cast<double>(), hi = link.mesh->bbox_max().cast<double>();
    Eigen::Vector2d px, a, b;
    for (int i = 0; i < 8; ++i) {  // the mesh box's corners
      if (!project(T * Eigen::Vector3d(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z()), px))
        return whole;
      x0 = std::min(x0, px.x()), x1 = std::max(x1, px.x()), y0 = std::min(y0, px.y()), y1 = std::max(y1, px.y());
    }
    if (project(T * link.proximal, a) && project(T * link.distal, b)) longest = std::max(longest, (b - a).norm());
  }
  const double m = longest + config_.edges.roi_margin_px;
  const cv::Rect box(cv::Point(static_cast<int>(std::floor(std::max(x0 - m, -1.0))), static_cast<int>(std::floor(std::max(y0 - m, -1.0)))),
                     cv::Point(static_cast<int>(std::ceil(std::min(x1 + m, cam.width() + 1.0))),
                               static_cast<int>(std::ceil(std::min(y1 + m, cam.height() + 1.0)))));
  const cv::Rect roi = box & whole;
  return roi.empty() ? whole : roi;  // the arm out of view: look everywhere
}

ChamferScore Tracker::chamfer(const std::vector<ContourSample>& samples, const EdgeResult& edges,
                              bool oriented) const {
  return truncated_chamfer(samples, edges.distance, config_.inlier_px,
                           oriented && !edges.direction.empty() ? &edges.direction : nullptr,
                           orientation_cos2(config_.engine.orientation_deg));
}

Tracker::Tracker(const Arm& arm, const Camera& camera, const TrackerConfig& config)
    : arm_(arm),
      camera_(camera),
      config_(validated(config)),
      edges_(camera, with_directions(config)),
      engine_(arm, edges_.pinhole(), config.engine_params(), config.device) {
  poses_.assign(arm.num_links(), Pose::Identity());
  previous_ = poses_;
  untracked_s_.assign(arm.num_links(), 0.0);
  confirmed_.assign(arm.num_links(), true);
  last_tracked_.assign(arm.num_links(), true);
  for (const Link& link : arm.links()) width_m_.push_back(detail::tube_width(link));
  if (kin()) q_ = q_previous_ = kin()->clamp(Eigen::VectorXd::Zero(kin()->num_dofs()));
}

std::vector<std::string> Tracker::joint_names() const { return kin() ? kin()->dof_names() : std::vector<std::string>{}; }

Tracker::Posture Tracker::posture_of(const Eigen::VectorXd& q) const { return {kin()->link_poses(T_world_root_, q), q}; }

Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

const std::string& Tracker::device_name() const { return engine_.device_name(); }

void Tracker::reset(const std::vector<Pose>& T_world_link, int frame, double fps) {
  if (static_cast<int>(T_world_link.size()) != arm_.num_links())
    throw FormatError("Tracker.reset: " + std::to_string(T_world_link.size()) + " poses for an arm of " +
                      std::to_string(arm_.num_links()) + " links");
  if (!(fps > 0)) throw FormatError("Tracker.reset: fps must be positive");
  poses_ = previous_ = T_world_link;
  if (kin()) {
    // The joint positions nearest the start posture; the root is the world,
    // the root link's own start pose, or (a root without geometry) solved with them.
    const KinematicFrame& root = kin()->frames()[0];
    const bool free_root = !kin()->root_is_world() && root.link < 0;
    T_world_root_ = root.link >= 0 ? T_world_link[root.link] : Pose::Identity();
    if (free_root) T_world_root_ = T_world_link[arm_.base_link()];
    const Eigen::VectorXd q0 = kin()->clamp(Eigen::VectorXd::Zero(kin()->num_dofs()));
    q_ = q_previous_ = kin()->inverse(T_world_root_, T_world_link, std::vector<bool>(arm_.num_links(), true), q0, free_root);
    poses_ = previous_ = kin()->link_poses(T_world_root_, q_);
  }
  have_previous_ = false;
  untracked_s_.assign(arm_.num_links(), 0.0);
  confirmed_.assign(arm_.num_links(), true);
  last_tracked_.assign(arm_.num_links(), true);
  frame_ = frame;
  fps_ = fps;
}

Tracker::Posture Tracker::predict() const {
  if (!kin())
    return {predict_link_poses(arm_, poses_, previous_, last_tracked_, have_previous_,
                               config_.prediction),
            Eigen::VectorXd()};
  return posture_of(predict_joints(*kin(), q_, q_previous_, last_tracked_, have_previous_,
                                   config_.prediction));
}

void Tracker::match(const EdgeResult& edges, const Pose& T_world_cam, const std::vector<Pose>& predicted,
                    const ViewpointGrid& grid, std::vector<Pose>& best, std::vector<bool>& tracked,
                    std::vector<double>& scores, std::vector<int>& inliers, TrackStep& out,
                    const OcclusionImage* occ) {
  const int n = arm_.num_links();
  const Pose T_cam_world = T_world_cam.inverse();
  std::vector<std::vector<Pose>> hyps(n);
  for (int l = 0; l < n; ++l)
    hyps[l] = viewpoint_hypotheses(T_cam_world * predicted[l], grid_pivot(arm_.links()[l], grid.pivot), grid);
  ScoreResult r = engine_.score(edges.distance, hyps, occ, directions(edges, config_), images_id_);
  out.timings.engine = r.timings;
  const int centre = grid.index(0, 0);
  for (int l = 0; l < n; ++l) {
    int b = r.best[l];
    if (b < 0) continue;
    const size_t row = static_cast<size_t>(l) * r.num_hypotheses;
    if (b != centre && r.inliers[row + centre] >= config_.engine.min_inliers &&
        r.score[row + centre] <= r.score[row + b] + config_.grid.switch_margin_px)
      b = centre;
    const size_t k = row + b;
    const bool good = r.samples[k] > 0 &&
                      r.inliers[k] >= config_.states.min_inlier_ratio * r.samples[k] && r.score[k] <= config_.states.max_score_px;
    if (!good) continue;
    // The share of the template inside the image (the engine counts only those).
    const auto tmpl = engine_.make_template(l, hyps[l][b]);
    const int inside = samples_inside(tmpl, engine_.camera().width(), engine_.camera().height());
    if (tmpl.empty() || inside < config_.states.min_in_image * static_cast<double>(tmpl.size())) continue;
    tracked[l] = true;
    best[l] = T_world_cam * hyps[l][b];
    scores[l] = r.score[k];
    inliers[l] = r.inliers[k];
  }
}

ChainAlignResult Tracker::fit_chain(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ,
                                    Posture& p) const {
  if (kin())
    return align_joints(engine_, arm_, T_world_cam, edges.distance, T_world_root_, p.q, p.T, config_.chain_params(), occ,
                        config_.engine.occlusion_margin_m, &edges.edges, edge_directions(edges));
  return align_chain(engine_, arm_, T_world_cam, edges.distance, p.T, config_.chain_params(), occ,
                     config_.engine.occlusion_margin_m, &edges.edges, edge_directions(edges));
}

TrackStep Tracker::step(const cv::Mat& image, const Pose& T_world_cam) {
  const auto t0 = Clock::now();
  const int n = arm_.num_links();
  TrackStep out;
  out.frame = frame_++;
  ++images_id_;
  const Pose T_cam_world = T_world_cam.inverse();

  auto t = Clock::now();
  const Posture prediction = predict();
  const std::vector<Pose>& predicted = prediction.T;
  out.timings.predict_ms = ms_since(t);

  // The arm at its prediction: which link hides which (step 7, beyond the
  // patent). It needs only the prediction, so it is drawn while the edges are
  // found (the two overlap where either leaves a core idle).
  std::future<OcclusionImage> occ_future;
  if (config_.engine.occlusion)
    occ_future = std::async(std::launch::async, [&]() {
      std::vector<Pose> T_cam_pred(n);
      for (int l = 0; l < n; ++l) T_cam_pred[l] = T_cam_world * predicted[l];
      return engine_.render_occlusion(T_cam_pred);
    });

  t = Clock::now();
  const cv::Rect roi = config_.edges.roi ? arm_region(T_cam_world, predicted) : cv::Rect();
  const EdgeResult edges = edges_.process(image, roi);
  out.timings.edges_ms = ms_since(t);

  if (!edges.ok) {
    // Nothing to see: report the prediction, keep the state for the next frame.
    out.frame_ok = false;
    out.problem = edges.problem;
    out.poses = predicted;
    out.q = prediction.q;
    out.states.assign(n, LinkState::Filled);
    out.scores.assign(n, config_.inlier_px);
    out.inliers.assign(n, 0);
    out.contours.assign(n, {});
    out.timings.total_ms = ms_since(t0);
    return out;
  }

  // Steps 6-13: match every link, keep the well-matched ones.
  t = Clock::now();
  Posture est = prediction;
  std::vector<bool> tracked(n, false);
  std::vector<double> scores(n, config_.inlier_px);
  std::vector<int> inliers(n, 0);
  OcclusionImage occ;
  if (config_.engine.occlusion) occ = occ_future.get();
  const OcclusionImage* occ_ptr = config_.engine.occlusion ? &occ : nullptr;
  match(edges, T_world_cam, predicted, config_.grid, est.T, tracked, scores, inliers, out, occ_ptr);
  int n_tracked = static_cast<int>(std::count(tracked.begin(), tracked.end(), true));
  if (n_tracked < config_.states.min_tracked_links) {
    // The arm is lost: search wider around the last good poses.
    out.recovered = true;
    match(edges, T_world_cam, poses_, config_.grid.recovery, est.T, tracked, scores, inliers, out, occ_ptr);
    n_tracked = static_cast<int>(std::count(tracked.begin(), tracked.end(), true));
  }
  out.timings.match_ms = ms_since(t);

  // Below the grid's step: every link through the chain, or each tracked link alone.
  t = Clock::now();
  std::vector<bool> jumped(n, false);  // re-acquired this frame (with what hangs from them)
  if (config_.alignment.method == Alignment::Chain) {
    Posture start = prediction;
    const bool from_grid = config_.alignment.start_from_grid || out.recovered;
    if (from_grid && kin()) {
      // The joint positions nearest the grid's poses of the tracked links.
      Pose root = T_world_root_;
      start.q = kin()->inverse(root, est.T, tracked, prediction.q);
      start.T = kin()->link_poses(T_world_root_, start.q);
    } else if (from_grid) {
      for (int l = 0; l < n; ++l)
        if (tracked[l]) start.T[l].linear() = est.T[l].linear();
    }
    // Also from the last poses: an extrapolated error must not run away. The
    // two fits are independent and run at once (each leaves a core idle part
    // of the time: its links' work is uneven).
    Posture still{poses_, q_};
    std::future<ChainAlignResult> fit2;
    if (config_.prediction.model == MotionModel::Velocity && have_previous_ && config_.alignment.two_starts)
      fit2 = std::async(std::launch::async, [&]() { return fit_chain(edges, T_world_cam, occ_ptr, still); });
    const ChainAlignResult fit = fit_chain(edges, T_world_cam, occ_ptr, start);
    if (fit2.valid() && fit2.get().image_score < fit.image_score) start = still;
    // A link stays tracked when it also sits well at the fitted pose.
    auto keep_sitting_well = [&]() {
      for (int l = 0; l < n; ++l) tracked[l] = tracked[l] && sits_well(l, start.T[l], edges, T_cam_world);
    };
    keep_sitting_well();
    const auto t_reacquire = Clock::now();
    if (config_.reacquire.enabled && reacquire(edges, T_world_cam, occ_ptr, start, tracked, jumped) > 0) keep_sitting_well();
    out.timings.reacquire_ms = ms_since(t_reacquire);
    est = start;
  } else if (config_.alignment.method == Alignment::Links) {
    for (int l = 0; l < n; ++l) {
      if (!tracked[l]) continue;
      AlignResult a = align_link(engine_, l, edges.distance, T_cam_world * est.T[l], config_.link_params());
      est.T[l] = T_world_cam * a.T_cam_link;
    }
    if (kin()) {
      Pose root = T_world_root_;
      est.q = kin()->inverse(root, est.T, tracked, est.q);
      est.T = kin()->link_poses(T_world_root_, est.q);
    }
  }
  out.timings.align_ms = ms_since(t) - out.timings.reacquire_ms;

  // Step 14: the others from the chain (from the mount when nothing is
  // tracked). With typed joints every link already follows from q: a link
  // the image did not give keeps its predicted joints.
  t = Clock::now();
  if (!kin()) fill_topology(arm_, tracked, predicted, est.T);
  out.timings.fill_ms = ms_since(t);

  // Step 15: all links together, tracked links held to their edges. With
  // typed joints the patent's gaps are zero by construction and the limits
  // hold at every step of the joint-space fit, so there is nothing to refine.
  t = Clock::now();
  for (int round = 0; round < config_.refine.rounds && !kin(); ++round) {
    std::vector<RefineLinkInput> in(n);
    for (int l = 0; l < n; ++l) {
      if (!tracked[l]) continue;
      in[l].tracked = true;
      for (const auto& s : engine_.make_template(l, T_cam_world * est.T[l])) in[l].model_points.push_back(s.model);
    }
    refine_arm(arm_, edges_.pinhole(), T_world_cam, edges.distance, in, est.T, config_.refine_params());
  }
  out.timings.refine_ms = ms_since(t);

  // Step 16: states and scores at the final poses. A pose that came out
  // non-finite (a degenerate fit) keeps the last one and is not tracked.
  if (kin() && !est.q.allFinite()) {
    est = Posture{poses_, q_};
    tracked.assign(n, false);
  }
  for (int l = 0; l < n; ++l) {
    if (!est.T[l].matrix().allFinite()) est.T[l] = poses_[l], tracked[l] = false;
    est.T[l].linear() = renormalized(est.T[l].linear());
  }
  const double dt = 1.0 / fps_;
  out.poses = est.T;
  out.q = est.q;
  out.states.resize(n);
  out.scores.resize(n);
  out.inliers.resize(n);
  out.contours.resize(n);
  for (int l = 0; l < n; ++l) {
    out.contours[l] = engine_.make_template(l, T_cam_world * est.T[l]);
    const ChamferScore sc = chamfer(out.contours[l], edges, false);
    out.scores[l] = sc.score;
    out.inliers[l] = sc.inliers;
    if (tracked[l]) {
      out.states[l] = LinkState::Tracked;
      untracked_s_[l] = 0;
      continue;
    }
    confirmed_[l] = false;  // its pose is a guess from here on
    // A filled link between two tracked neighbours is pinned by both joints.
    const int parent = arm_.parent_link(l);
    bool child_tracked = false;
    for (int jk : arm_.child_joints(l)) child_tracked |= tracked[arm_.joints()[jk].child];
    const bool bridged = (parent < 0 || tracked[parent]) && child_tracked;
    untracked_s_[l] = bridged ? 0 : untracked_s_[l] + dt;
    out.states[l] = untracked_s_[l] > config_.states.lost_after_s ? LinkState::Lost : LinkState::Filled;
  }

  previous_ = poses_;
  poses_ = est.T;
  q_previous_ = q_;
  q_ = est.q;
  last_tracked_ = tracked;
  // A re-acquired link's jump is no motion to extrapolate.
  for (int l = 0; l < n; ++l) {
    if (!jumped[l]) continue;
    previous_[l] = est.T[l];
    if (kin())
      for (int d : kin()->group_dofs(l)) q_previous_[d] = q_[d];
  }
  have_previous_ = true;
  out.rig = suggest_rig(arm_, est.T, edges_.pinhole(), config_.rig, ring_angle_deg_);
  out.timings.total_ms = ms_since(t0);
  return out;
}

}  // namespace linktrack
