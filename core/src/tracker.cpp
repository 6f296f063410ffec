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

namespace linktrack {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

EdgeParams with_directions(const TrackerConfig& c) {
  EdgeParams p = c.edges;
  p.directions = c.oriented_grid || c.min_oriented_ratio > 0 || c.reacquire ||
                 (c.alignment == "chain" && c.chain.edge_search);
  return p;
}

// The edge tangents, when the edge stage made them.
const cv::Mat* edge_directions(const EdgeResult& edges) { return edges.direction.empty() ? nullptr : &edges.direction; }

// The edge directions for the grid's oriented matching, when it is on.
const cv::Mat* directions(const EdgeResult& edges, const TrackerConfig& c) {
  return c.oriented_grid ? edge_directions(edges) : nullptr;
}

// Re-aiming a link below a re-acquired one (TrackerConfig::reacquire_descend):
// a template with more than kMaxOverlap of its samples within kOverlapPx of
// another link's lies on that link's outline.
constexpr int kOverlapPx = 2;
constexpr double kMaxOverlap = 0.25;

// Turns link l, and everything hanging from it, by the rotation that takes
// its orientation to R_world_link, then closes the chain.
void swing_cone(const Arm& arm, int l, const Eigen::Matrix3d& R_world_link, std::vector<Pose>& poses) {
  const Eigen::Matrix3d D = R_world_link * poses[l].linear().transpose();
  for (int d : arm.subtree(l)) poses[d].linear() = D * poses[d].linear();
  poses = close_chain(arm, poses);
}

// Twice the 90th percentile of the vertices' distances from the link's axis:
// the tube, not the rare part that sticks out.
double tube_width(const Link& link) {
  const Eigen::Vector3d a = link.proximal, u = (link.distal - link.proximal).normalized();
  std::vector<double> r;
  for (const Eigen::Vector3f& v : link.mesh->vertices()) {
    const Eigen::Vector3d d = v.cast<double>() - a;
    r.push_back((d - d.dot(u) * u).norm());
  }
  if (r.empty() || !u.allFinite()) return 0.0;
  const size_t k = std::min(r.size() - 1, static_cast<size_t>(0.9 * r.size()));
  std::nth_element(r.begin(), r.begin() + k, r.end());
  return 2.0 * r[k];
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
  const double m = longest + config_.edge_roi_margin_px;
  const cv::Rect box(cv::Point(static_cast<int>(std::floor(std::max(x0 - m, -1.0))), static_cast<int>(std::floor(std::max(y0 - m, -1.0)))),
                     cv::Point(static_cast<int>(std::ceil(std::min(x1 + m, cam.width() + 1.0))),
                               static_cast<int>(std::ceil(std::min(y1 + m, cam.height() + 1.0)))));
  const cv::Rect roi = box & whole;
  return roi.empty() ? whole : roi;  // the arm out of view: look everywhere
}

ChamferScore Tracker::chamfer(const std::vector<ContourSample>& samples, const EdgeResult& edges,
                              bool oriented) const {
  return truncated_chamfer(samples, edges.distance, config_.engine.inlier_px,
                           oriented && !edges.direction.empty() ? &edges.direction : nullptr,
                           orientation_cos2(config_.engine.orientation_deg));
}

Tracker::Tracker(const Arm& arm, const Camera& camera, const TrackerConfig& config)
    : arm_(arm),
      camera_(camera),
      config_(config),
      edges_(camera, with_directions(config)),
      engine_(arm, edges_.pinhole(), config.engine, config.device) {
  poses_.assign(arm.num_links(), Pose::Identity());
  previous_ = poses_;
  untracked_s_.assign(arm.num_links(), 0.0);
  confirmed_.assign(arm.num_links(), true);
  last_tracked_.assign(arm.num_links(), true);
  for (const Link& link : arm.links()) width_m_.push_back(tube_width(link));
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
                               MotionParams{config_.motion_model, config_.velocity_damping}),
            Eigen::VectorXd()};
  return posture_of(predict_joints(*kin(), q_, q_previous_, last_tracked_, have_previous_,
                                   MotionParams{config_.motion_model, config_.velocity_damping}));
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
        r.score[row + centre] <= r.score[row + b] + config_.switch_margin_px)
      b = centre;
    const size_t k = row + b;
    const bool good = r.samples[k] > 0 &&
                      r.inliers[k] >= config_.min_inlier_ratio * r.samples[k] && r.score[k] <= config_.max_score_px;
    if (!good) continue;
    // The share of the template inside the image (the engine counts only those).
    const auto tmpl = engine_.make_template(l, hyps[l][b]);
    const int inside = samples_inside(tmpl, engine_.camera().width(), engine_.camera().height());
    if (tmpl.empty() || inside < config_.min_in_image * static_cast<double>(tmpl.size())) continue;
    tracked[l] = true;
    best[l] = T_world_cam * hyps[l][b];
    scores[l] = r.score[k];
    inliers[l] = r.inliers[k];
  }
}

ChainAlignResult Tracker::fit_chain(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ,
                                    Posture& p) const {
  if (kin())
    return align_joints(engine_, arm_, T_world_cam, edges.distance, T_world_root_, p.q, p.T, config_.chain, occ,
                        config_.engine.occlusion_margin_m, &edges.edges, edge_directions(edges));
  return align_chain(engine_, arm_, T_world_cam, edges.distance, p.T, config_.chain, occ,
                     config_.engine.occlusion_margin_m, &edges.edges, edge_directions(edges));
}

Tracker::Hypotheses Tracker::joint_hypotheses(const Pose& T_cam_world, const Posture& p, int l) const {
  Hypotheses h;
  if (!kin()) {
    const int parent = arm_.parent_link(l);
    const int joint = arm_.parent_joint(l);
    const Eigen::Vector3d parent_axis = (T_cam_world.linear() * p.T[parent].linear()) * arm_.links()[parent].axis();
    h.T_cam_link = joint_cone_hypotheses(T_cam_world * p.T[l], arm_.links()[l], parent_axis,
                                         std::min(arm_.joints()[joint].max_bend_deg, config_.reacquire_max_bend_deg),
                                         config_.reacquire_step_deg);
    return h;
  }
  const std::vector<int>& group = kin()->group_dofs(l);
  if (group.empty()) return h;
  for (const Eigen::VectorXd& g : joint_group_grid(*kin(), group, p.q, config_.reacquire_step_deg, config_.reacquire_max_bend_deg)) {
    Eigen::VectorXd q = p.q;
    for (size_t i = 0; i < group.size(); ++i) q[group[i]] = g[i];
    h.T_cam_link.push_back(T_cam_world * kin()->link_poses(T_world_root_, q)[l]);
    h.group_q.push_back(g);
  }
  return h;
}

void Tracker::swing(int l, const Hypotheses& hyps, int h, const Pose& T_world_cam, Posture& p) const {
  if (!kin()) {
    swing_cone(arm_, l, (T_world_cam * hyps.T_cam_link[h]).linear(), p.T);
    return;
  }
  const std::vector<int>& group = kin()->group_dofs(l);
  for (size_t i = 0; i < group.size(); ++i) p.q[group[i]] = hyps.group_q[h][i];
  p.T = kin()->link_poses(T_world_root_, p.q);
}

Tracker::ConeScores Tracker::score_cones(const EdgeResult& edges, const OcclusionImage* occ,
                                         const std::vector<std::vector<Pose>>& cones) {
  const int n = arm_.num_links();
  ConeScores out;
  out.whole.resize(n);
  out.valid.resize(n);
  out.outside.assign(n, 0.0);
  out.full.assign(n, 1.0);
  const ScoreResult r = engine_.score(edges.distance, cones, occ, edge_directions(edges), images_id_);
  for (int l = 0; l < n; ++l) {
    const int count = static_cast<int>(cones[l].size());
    if (count == 0) continue;
    // A template partly outside the image is scored over its whole size
    // (the guess's template size standing for every hypothesis'): a sample
    // outside counts as the cone's median score, the score of the texture
    // here, so a sliver at the border wins nothing by its few good samples
    // and a link half out of the image loses nothing either. A template
    // smaller than the guess's (a link seen end-on) is thus drawn towards
    // the median: the mean of fewer samples is noisier, and scored over
    // their own sizes such templates won cones of 60-200 by chance (-0.6
    // points over 64 generated sequences).
    const size_t row = static_cast<size_t>(l) * r.num_hypotheses;
    const double full = std::max(1.0, static_cast<double>(engine_.make_template(l, cones[l][0]).size()));
    std::vector<float> scored;
    for (int h = 0; h < count; ++h)
      if (r.samples[row + h] > 0) scored.push_back(r.score[row + h]);
    if (scored.empty()) continue;
    std::nth_element(scored.begin(), scored.begin() + scored.size() / 2, scored.end());
    const double outside = scored[scored.size() / 2];
    out.outside[l] = outside;
    out.full[l] = full;
    out.whole[l].resize(count);
    out.valid[l].resize(count);
    for (int h = 0; h < count; ++h) {
      const size_t k = row + h;
      out.whole[l][h] = whole_size_score({r.score[k], r.inliers[k], r.samples[k]}, static_cast<size_t>(full), outside, 1.0);
      out.valid[l][h] = r.inliers[k] >= config_.engine.min_inliers && r.inliers[k] >= config_.min_inlier_ratio * r.samples[k];
    }
  }
  return out;
}

bool Tracker::OutlineMask::covers(const std::vector<ContourSample>& tmpl) const {
  int on = 0, inside = 0;
  for (const ContourSample& q : tmpl) {
    const int x = cvRound(q.px.x()), y = cvRound(q.px.y());
    if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows) continue;
    ++inside;
    on += mask.at<uint8_t>(y, x) != 0;
  }
  return on > kMaxOverlap * inside;
}

Tracker::OutlineMask Tracker::outlines_beside(const Pose& T_cam_world, const std::vector<Pose>& poses, int l) const {
  const Camera& cam = engine_.camera();
  OutlineMask out;
  out.mask = cv::Mat(cam.height(), cam.width(), CV_8U, cv::Scalar(0));
  std::vector<bool> below(poses.size(), false);
  for (int d : arm_.subtree(l)) below[d] = true;
  for (size_t k = 0; k < poses.size(); ++k)
    if (!below[k])
      for (const ContourSample& q : engine_.make_template(static_cast<int>(k), T_cam_world * poses[k]))
        cv::circle(out.mask, cv::Point(cvRound(q.px.x()), cvRound(q.px.y())), kOverlapPx, cv::Scalar(255), -1);
  return out;
}

void Tracker::descend(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ, int l,
                      Posture& posture) {
  const int n = arm_.num_links();
  const Pose T_cam_world = T_world_cam.inverse();
  auto children = [&](const std::vector<int>& links) {
    std::vector<int> out;
    for (int a : links)
      for (int jk : arm_.child_joints(a)) out.push_back(arm_.joints()[jk].child);
    return out;
  };
  for (std::vector<int> level = children({l}); !level.empty(); level = children(level)) {
    std::vector<Hypotheses> hyps(n);
    std::vector<std::vector<Pose>> cones(n);
    for (int c : level) {
      hyps[c] = joint_hypotheses(T_cam_world, posture, c);
      cones[c] = hyps[c].T_cam_link;
    }
    const ConeScores s = score_cones(edges, occ, cones);
    for (int c : level) {
      if (s.whole[c].empty()) continue;  // out of view: carried along
      // The cone's templates by score; the first that does not lie on the
      // other links, if it beats being carried along rigidly.
      std::vector<int> order;
      for (int h = 1; h < static_cast<int>(cones[c].size()); ++h)
        if (s.valid[c][h] && s.whole[c][h] < s.whole[c][0]) order.push_back(h);
      if (order.empty()) continue;
      std::sort(order.begin(), order.end(), [&](int a, int b) { return s.whole[c][a] < s.whole[c][b]; });
      const OutlineMask others = outlines_beside(T_cam_world, posture.T, c);
      for (int h : order)
        if (!others.covers(engine_.make_template(c, cones[c][h]))) {
          swing(c, hyps[c], h, T_world_cam, posture);
          break;
        }
    }
  }
}

int Tracker::reacquire(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ,
                       Posture& posture, std::vector<bool>& tracked, std::vector<bool>& jumped) {
  const std::vector<Pose>& poses = posture.T;
  const int n = arm_.num_links();
  const Pose T_cam_world = T_world_cam.inverse();
  const Camera& cam = engine_.camera();
  std::vector<Hypotheses> hyps(n);
  std::vector<std::vector<Pose>> cones(n);
  bool any = false;
  for (int l = 0; l < n; ++l) {
    const int parent = arm_.parent_link(l);
    // Candidates (see TrackerConfig::reacquire): a link whose parent is
    // tracked, unless it is tracked and confirmed and not in turn for a check-up.
    const int every = config_.reacquire_check_every;
    const bool checkup = every > 0 && frame_ % every == 0 && (frame_ / every) % n == l;
    if ((tracked[l] && confirmed_[l] && !checkup) || parent < 0 || !tracked[parent]) continue;
    hyps[l] = joint_hypotheses(T_cam_world, posture, l);
    cones[l] = hyps[l].T_cam_link;
    any = !cones[l].empty() || any;
  }
  if (!any) return 0;
  const ConeScores scored = score_cones(edges, occ, cones);
  int moved = 0;
  for (int l : arm_.order()) {
    // A link that moved with its parent here was scored where it hung before: next frame.
    if (jumped[l] || scored.whole[l].empty()) continue;  // (empty: not searched, or nothing in view)
    const std::vector<double>& whole = scored.whole[l];
    const int count = static_cast<int>(cones[l].size());
    int best = -1;
    for (int h = 1; h < count; ++h)
      if (scored.valid[l][h] && (best < 0 || whole[h] < whole[best])) best = h;
    if (best < 0) continue;
    const double guess = whole[0], outside = scored.outside[l], full = scored.full[l];
    // Confirmed only once the link is mostly in the image: until then it is searched again every frame.
    const auto confirmable = [&](const std::vector<ContourSample>& tmpl) {
      return samples_inside(tmpl, cam.width(), cam.height()) >= config_.reacquire_confirm_in_image * tmpl.size();
    };
    if (whole[best] > guess - config_.reacquire_margin_px) {
      // The guess is as good as any.
      confirmed_[l] = tracked[l] && confirmable(engine_.make_template(l, T_cam_world * poses[l]));
      continue;
    }
    // The cone's best of many coarse templates beats a fitted guess by
    // chance too: it must still beat it once fitted itself.
    Posture trial = posture;
    swing(l, hyps[l], best, T_world_cam, trial);
    if (config_.reacquire_descend) descend(edges, T_world_cam, occ, l, trial);
    fit_chain(edges, T_world_cam, occ, trial);
    // ... and the links it moves or hangs from must not lose by it (a link
    // swung onto its neighbour's edges takes them from the neighbour): the
    // sum over its parent and its subtree of each one's whole-size score,
    // in the units of link l's. Each link weighs its template's size at the
    // guess at both poses: weighed by its own, a subtree swung nearer the
    // camera out of the image lost by its sample count alone.
    std::vector<int> affected = arm_.subtree(l);
    affected.push_back(arm_.parent_link(l));
    std::vector<double> weight;  // filled by the guess's pass
    // Each template is made once and scored both ways; link l's also says
    // whether it could be confirmed there.
    struct Fit {
      double oriented = 0, plain = 0;
      bool confirmable = false;
    };
    auto fitted = [&](const std::vector<Pose>& P, bool at_guess) {
      Fit f;
      for (size_t i = 0; i < affected.size(); ++i) {
        const int k = affected[i];
        const auto tmpl = engine_.make_template(k, T_cam_world * P[k]);
        if (at_guess) weight.push_back(static_cast<double>(tmpl.size()));
        if (k == l) f.confirmable = confirmable(tmpl);
        const ChamferScore o = chamfer(tmpl, edges, true), p = chamfer(tmpl, edges, false);
        f.oriented += whole_size_score(o, tmpl.size(), outside, weight[i]);
        f.plain += whole_size_score(p, tmpl.size(), config_.engine.inlier_px, weight[i]);
      }
      f.oriented /= full;
      f.plain /= full;
      return f;
    };
    const Fit at_guess = fitted(poses, true), at_trial = fitted(trial.T, false);
    // A confirmed link (a check-up) is moved only when the plain score agrees:
    // at 320x240 the ring edges beside a tube's silhouette fail the
    // orientation test at its true pose too, and a sound link was swung away.
    const bool was_confirmed = tracked[l] && confirmed_[l];
    if (at_trial.oriented > at_guess.oriented - config_.reacquire_margin_px ||
        (was_confirmed && at_trial.plain > at_guess.plain)) {
      confirmed_[l] = tracked[l] && at_guess.confirmable;
      continue;
    }
    posture = trial;
    for (int d : arm_.subtree(l)) jumped[d] = true;
    tracked[l] = true;
    confirmed_[l] = at_trial.confirmable;
    ++moved;
  }
  return moved;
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
  if (config_.occlusion)
    occ_future = std::async(std::launch::async, [&]() {
      std::vector<Pose> T_cam_pred(n);
      for (int l = 0; l < n; ++l) T_cam_pred[l] = T_cam_world * predicted[l];
      return engine_.render_occlusion(T_cam_pred);
    });

  t = Clock::now();
  const cv::Rect roi = config_.edge_roi ? arm_region(T_cam_world, predicted) : cv::Rect();
  const EdgeResult edges = edges_.process(image, roi);
  out.timings.edges_ms = ms_since(t);

  if (!edges.ok) {
    // Nothing to see: report the prediction, keep the state for the next frame.
    out.frame_ok = false;
    out.problem = edges.problem;
    out.poses = predicted;
    out.q = prediction.q;
    out.states.assign(n, LinkState::Filled);
    out.scores.assign(n, config_.engine.inlier_px);
    out.inliers.assign(n, 0);
    out.contours.assign(n, {});
    out.timings.total_ms = ms_since(t0);
    return out;
  }

  // Steps 6-13: match every link, keep the well-matched ones.
  t = Clock::now();
  Posture est = prediction;
  std::vector<bool> tracked(n, false);
  std::vector<double> scores(n, config_.engine.inlier_px);
  std::vector<int> inliers(n, 0);
  OcclusionImage occ;
  if (config_.occlusion) occ = occ_future.get();
  const OcclusionImage* occ_ptr = config_.occlusion ? &occ : nullptr;
  match(edges, T_world_cam, predicted, config_.grid, est.T, tracked, scores, inliers, out, occ_ptr);
  int n_tracked = static_cast<int>(std::count(tracked.begin(), tracked.end(), true));
  if (n_tracked < config_.min_tracked_links) {
    // The arm is lost: search wider around the last good poses.
    out.recovered = true;
    match(edges, T_world_cam, poses_, config_.recovery_grid, est.T, tracked, scores, inliers, out, occ_ptr);
    n_tracked = static_cast<int>(std::count(tracked.begin(), tracked.end(), true));
  }
  out.timings.match_ms = ms_since(t);

  // Below the grid's step: every link through the chain, or each tracked link alone.
  t = Clock::now();
  std::vector<bool> jumped(n, false);  // re-acquired this frame (with what hangs from them)
  if (config_.alignment == "chain") {
    Posture start = prediction;
    const bool from_grid = config_.start_from_grid || out.recovered;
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
    if (config_.motion_model == "velocity" && have_previous_ && config_.two_starts)
      fit2 = std::async(std::launch::async, [&]() { return fit_chain(edges, T_world_cam, occ_ptr, still); });
    const ChainAlignResult fit = fit_chain(edges, T_world_cam, occ_ptr, start);
    if (fit2.valid() && fit2.get().image_score < fit.image_score) start = still;
    // A link stays tracked when it also sits well at the fitted pose.
    auto keep_sitting_well = [&]() {
      for (int l = 0; l < n; ++l) {
        if (!tracked[l]) continue;
        const auto tmpl = engine_.make_template(l, T_cam_world * start.T[l]);
        const ChamferScore sc = chamfer(tmpl, edges, false);
        tracked[l] = sc.count > 0 && sc.score <= config_.max_score_px &&
                     sc.inliers >= config_.min_inlier_ratio * sc.count && sc.inliers >= config_.engine.min_inliers;
        if (!tracked[l] || !(config_.min_oriented_ratio > 0)) continue;
        const Link& link = arm_.links()[l];
        const double z = (T_cam_world * start.T[l] * (0.5 * (link.proximal + link.distal))).z();
        const double width_px = z > 0 ? width_m_[l] * engine_.camera().fx() / z : 0.0;
        if (width_px >= config_.oriented_min_width_px) {
          const ChamferScore o = chamfer(tmpl, edges, true);
          tracked[l] = o.inliers >= config_.min_oriented_ratio * o.count;
        }
      }
    };
    keep_sitting_well();
    const auto t_reacquire = Clock::now();
    if (config_.reacquire && reacquire(edges, T_world_cam, occ_ptr, start, tracked, jumped) > 0) keep_sitting_well();
    out.timings.reacquire_ms = ms_since(t_reacquire);
    est = start;
  } else if (config_.alignment == "links") {
    for (int l = 0; l < n; ++l) {
      if (!tracked[l]) continue;
      AlignResult a = align_link(engine_, l, edges.distance, T_cam_world * est.T[l], config_.align);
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
  for (int round = 0; round < config_.refine_rounds && !kin(); ++round) {
    std::vector<RefineLinkInput> in(n);
    for (int l = 0; l < n; ++l) {
      if (!tracked[l]) continue;
      in[l].tracked = true;
      for (const auto& s : engine_.make_template(l, T_cam_world * est.T[l])) in[l].model_points.push_back(s.model);
    }
    refine_arm(arm_, edges_.pinhole(), T_world_cam, edges.distance, in, est.T, config_.refine);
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
    out.states[l] = untracked_s_[l] > config_.lost_after_s ? LinkState::Lost : LinkState::Filled;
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

RigSuggestion suggest_rig(const Arm& arm, const std::vector<Pose>& T_world_link, const Camera& camera,
                          const RigParams& rig, double current_ring_angle_deg) {
  // The arm's main part: its joint points (proximal and distal of every link).
  std::vector<Eigen::Vector3d> pts;
  for (int l = 0; l < arm.num_links(); ++l) {
    pts.push_back(T_world_link[l] * arm.links()[l].proximal);
    pts.push_back(T_world_link[l] * arm.links()[l].distal);
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : pts) centre += p;
  centre /= static_cast<double>(pts.size());
  // The arm's horizontal sway: seen side-on, its bend shows best, so the
  // ring angle is perpendicular to it, on the side nearer the current angle.
  Eigen::Vector2d sway = (centre - pts.front()).head<2>();
  double angle = current_ring_angle_deg;
  if (sway.norm() > 1e-3) {
    const double a = std::atan2(sway.y(), sway.x()) * 180.0 / M_PI;
    double best = a + 90.0, alt = a - 90.0;
    auto wrap = [](double d) { return std::remainder(d, 360.0); };
    if (std::abs(wrap(alt - current_ring_angle_deg)) < std::abs(wrap(best - current_ring_angle_deg))) best = alt;
    angle = wrap(best);
  }
  const double rad = angle * M_PI / 180.0;
  const Eigen::Vector3d cam(rig.ring_radius_m * std::cos(rad), rig.ring_radius_m * std::sin(rad), rig.ring_height_m);
  // Pitch: the angle below the horizon that centres the arm (positive = down).
  const Eigen::Vector3d to = centre - cam;
  double pitch = std::atan2(-to.z(), to.head<2>().norm()) * 180.0 / M_PI;
  pitch = std::clamp(pitch, rig.pitch_min_deg, rig.pitch_max_deg);
  // How much of the arm that camera sees (looking at the centre at that pitch).
  const Eigen::Vector3d horiz = Eigen::Vector3d(-cam.x(), -cam.y(), 0).normalized();
  const double pr = pitch * M_PI / 180.0;
  const Eigen::Vector3d z = (std::cos(pr) * horiz - std::sin(pr) * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d x = z.cross(-Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  int inside = 0;
  for (const auto& p : pts) {
    const Eigen::Vector3d d = p - cam;
    const Eigen::Vector2d px = camera.project_pinhole({d.dot(x), d.dot(y), d.dot(z)});
    inside += px.allFinite() && px.x() >= 0 && px.y() >= 0 && px.x() < camera.width() && px.y() < camera.height();
  }
  RigSuggestion s;
  s.ring_angle_deg = angle;
  s.pitch_deg = pitch;
  s.in_view_fraction = pts.empty() ? 0 : static_cast<double>(inside) / pts.size();
  return s;
}

}  // namespace linktrack
