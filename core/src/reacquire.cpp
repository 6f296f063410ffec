// Re-acquisition (ReacquireConfig): a link whose pose is only a
// guess, and in turn one tracked link per frame, searched over its whole
// joint (the cone of a spherical joint, the range of a joint group) from its
// parent's pose; the best hypothesis, with the links below it re-aimed and
// the chain fitted, replaces the guess when it scores better.
#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "linktrack/tracker.h"
#include "linktrack/viewpoints.h"
#include "tracker_internal.h"

namespace linktrack {

using detail::edge_directions;

namespace {

// Re-aiming a link below a re-acquired one (ReacquireConfig::descend):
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

}  // namespace

Tracker::Hypotheses Tracker::joint_hypotheses(const Pose& T_cam_world, const Posture& p, int l) const {
  Hypotheses h;
  if (!kin()) {
    const int parent = arm_.parent_link(l);
    const int joint = arm_.parent_joint(l);
    const Eigen::Vector3d parent_axis = (T_cam_world.linear() * p.T[parent].linear()) * arm_.links()[parent].axis();
    h.T_cam_link = joint_cone_hypotheses(T_cam_world * p.T[l], arm_.links()[l], parent_axis,
                                         std::min(arm_.joints()[joint].max_bend_deg, config_.reacquire.max_bend_deg),
                                         config_.reacquire.step_deg);
    return h;
  }
  const std::vector<int>& group = kin()->group_dofs(l);
  if (group.empty()) return h;
  for (const Eigen::VectorXd& g : joint_group_grid(*kin(), group, p.q, config_.reacquire.step_deg, config_.reacquire.max_bend_deg)) {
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
      out.valid[l][h] = r.inliers[k] >= config_.engine.min_inliers && r.inliers[k] >= config_.states.min_inlier_ratio * r.samples[k];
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
    // Candidates (see ReacquireConfig): a link whose parent is
    // tracked, unless it is tracked and confirmed and not in turn for a check-up.
    const int every = config_.reacquire.check_every;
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
      return samples_inside(tmpl, cam.width(), cam.height()) >= config_.reacquire.confirm_in_image * tmpl.size();
    };
    if (whole[best] > guess - config_.reacquire.margin_px) {
      // The guess is as good as any.
      confirmed_[l] = tracked[l] && confirmable(engine_.make_template(l, T_cam_world * poses[l]));
      continue;
    }
    // The cone's best of many coarse templates beats a fitted guess by
    // chance too: it must still beat it once fitted itself.
    Posture trial = posture;
    swing(l, hyps[l], best, T_world_cam, trial);
    if (config_.reacquire.descend) descend(edges, T_world_cam, occ, l, trial);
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
        f.plain += whole_size_score(p, tmpl.size(), config_.inlier_px, weight[i]);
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
    if (at_trial.oriented > at_guess.oriented - config_.reacquire.margin_px ||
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

}  // namespace linktrack
