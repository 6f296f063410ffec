// The tracker: the online loop of the method (steps 4-16). Per frame, from
// the camera image and the camera's known pose T_world_camera:
//   1. edges and their distance transform (EdgeExtractor; undistorted image);
//   2. prediction of every link from its last poses (prediction.h: a tracked
//      link moves on as it moved, the others keep their joints);
//   3. every link's templates at the viewpoint grid around its prediction,
//      scored in one pass of the template engine (Vulkan, or the C++
//      reference), samples hidden by other links dropped: a link whose best
//      template keeps at least min_inliers inliers, enough of them, a good
//      score and mostly inside the image is a candidate for "tracked";
//   4. the chain fit (chain_align.h): every link's rotation about its joint
//      fitted to the edges at once, from the prediction and from the last
//      poses (the better fit wins); candidates that sit well at the fit are
//      tracked;
//   4b. re-acquisition (one more engine pass): links whose pose is only a
//      guess (coming back into view, matched about a filled pose) and, in
//      turn, one tracked link per frame are searched over their whole joint
//      cone from their parent's pose with the oriented score; a clearly
//      better template, fitted, replaces the guess;
//   5. the others are filled from the chain (fill_topology);
//   6. all links are refined together with NLopt (refine_arm): joints closed,
//      links near their estimates, tracked links on their edges, joint limits;
//   7. states: tracked / filled / lost, with score and inliers.
// Losing the whole arm (too few links tracked) starts a recovery: a wider
// viewpoint search around the last good poses, then the chain's kinematics
// from the mount, before links are reported lost. A frame that cannot be used
// (empty, blank) leaves the state as it was and is reported.
//
//   Tracker tracker(arm, camera, TrackerConfig{});
//   tracker.reset(initial_T_world_link, 0, fps);
//   TrackStep s = tracker.step(image_bgr, T_world_camera);   // s.poses, s.states, ...
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/align.h"
#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/chain_align.h"
#include "linktrack/edges.h"
#include "linktrack/pose.h"
#include "linktrack/refine.h"
#include "linktrack/rig.h"
#include "linktrack/sequence.h"
#include "linktrack/template_engine.h"
#include "linktrack/viewpoints.h"

namespace linktrack {

// The refinement's budget per frame: a few milliseconds (the evaluations
// count, not wall-clock time, so results do not depend on the machine's
// load), spent only where the estimate is inconsistent (RefineParams::skip_consistent).
inline RefineParams tracker_refine_defaults() {
  RefineParams p;
  p.max_evaluations = 60;
  p.skip_consistent = true;
  return p;
}

// Every weight, threshold and grid size of the tracker. JSON round trip:
// to_json() / TrackerConfig::from_json(); keys missing from a file keep
// their defaults; unknown keys are an error (a typo would silently change
// nothing).
struct TrackerConfig {
  std::string device;  // "" = default Vulkan device, a device name, or "cpu"
  EdgeParams edges;  // directions are computed when oriented_grid, reacquire or min_oriented_ratio is on
  EngineParams engine;
  // The grid search with oriented matching (engine.orientation_deg): over
  // texture a template finds edges near every sample, few running along its
  // contour, and the states' thresholds then judge the oriented inliers. With
  // re-acquisition it gained +6.0 +- 3.3 and +1.7 +- 1.8 points on two sets
  // of 16 generated sequences and +2.2 on the sample's spread (bench
  // spread); the gain is in the judging (a link left on texture stops being
  // tracked and is searched again: with the plain score judging the oriented
  // pick it was +1.2 and -1.5). It stays off because at 320x240, where a
  // tube's true pose fails the orientation test for half its samples, it
  // left a returning arm 40-100 mm off (test_arm_vanishes_and_comes_back),
  // and at 640x480 it re-acquired a link started 20-30 degrees off 8 frames later.
  bool oriented_grid = false;
  // The per-frame search: 5 x 5 at 3 degrees (the span of 7 x 7 at 2, half
  // the templates: the chain fit refines below the step, re-acquisition
  // covers larger errors; 0.8-1.1 points of in-view success lost on 32
  // generated sequences, 2.3 ms a frame saved on lavapipe).
  ViewpointGrid grid{2, 2, 3.0, Pivot::MeshCentre};
  ViewpointGrid recovery_grid{7, 7, 4.0, Pivot::MeshCentre};  // the wider search after losing the arm
  // Edges only about the arm's predicted image (edge_roi): the box of every
  // link's predicted mesh box, widened by the longest link's image length
  // (re-acquisition swings a link about its joint) and edge_roi_margin_px;
  // the whole image when a link is behind the camera or the arm is out of view.
  bool edge_roi = true;
  double edge_roi_margin_px = 24.0;
  // Prediction (prediction.h): "velocity" extrapolates each tracked link's
  // last motion (damped) and carries the others' joints with their parents,
  // "constant" keeps every link's last world pose.
  std::string motion_model = "velocity";
  double velocity_damping = 0.7;
  // A link is tracked when its best template has at least engine.min_inliers
  // inliers, at least min_inlier_ratio of its samples inliers, and a score
  // (truncated chamfer, px) of at most max_score_px.
  double min_inlier_ratio = 0.35;
  double max_score_px = 4.5;
  // ... and at least this fraction of its template's samples inside the
  // image (a link mostly outside it matches whatever edges the rest hits).
  double min_in_image = 0.5;
  // ... and, at its fitted pose, at least this fraction of its samples
  // inliers of the oriented score (engine.orientation_deg, the edges'
  // directions): over texture nearly every sample is near some edge, few near
  // one running along its contour, so a link left on texture stops being
  // tracked and re-acquisition searches it again. The test applies to a link
  // whose tube is at least oriented_min_width_px wide in the image (its
  // width: twice the 90th percentile of its vertices' distances from its
  // axis, over the depth of its axis' midpoint): thinner, the edges'
  // directions are too rough and true poses fail it (at 320x240, tubes of
  // 12-18 px, it dropped correct links and a returning arm ended 67 mm off).
  // 0.5 with the width test at 25 px: +8.2 +- 2.6 and +4.2 +- 2.0 points on
  // two sets of 16 generated sequences (tubes 18-43 px), the sample's spread
  // (bench spread) 88.2 % against 85.0; on the demo sequence -1.0 (at 20 px:
  // the same on the sets, -3.4 on the demo). 0.55 dropped a correct link in
  // a tenth of the frames of the loop test. 0 turns it off.
  double min_oriented_ratio = 0.5;
  double oriented_min_width_px = 25.0;
  // The grid's best replaces the prediction only when it scores better by
  // this much (px): on a flat score the prediction is the better guess.
  double switch_margin_px = 0.05;
  // Samples hidden by another link at its predicted pose do not count
  // (depth and label image of the arm rendered each frame).
  bool occlusion = true;
  // After the grid search: "chain" fits all links through the kinematic chain
  // (joint rotations), "links" aligns each tracked link on its own, "none" keeps the grid's poses.
  std::string alignment = "chain";
  // Re-acquisition: a link whose pose is only a guess is searched over its
  // whole joint cone, from its parent's pose: a link that is not tracked
  // while its parent is (out of view, coming back, or lost on its own), one
  // matched now about a filled pose (not yet confirmed, below), and, every
  // reacquire_check_every frames, one tracked link in turn (a link held on
  // texture by the local fit is found again). The cone's axis directions lie
  // on rings reacquire_step_deg apart up to the joint's max_bend_deg (at most
  // reacquire_max_bend_deg: a joint without a limit would cost hundreds of
  // templates a frame on lavapipe); they are
  // scored with the oriented score (engine.orientation_deg; texture has edges
  // near every sample, few along the contour), a sample outside the image
  // counting as the cone's median. The best template, fitted by the chain
  // fit, replaces the guess when it beats it by reacquire_margin_px, summed
  // over the link, its parent and its subtree (and, for a tracked and
  // confirmed link, when the plain score agrees); the link
  // is then tracked (if it also sits well by the states' thresholds) and its
  // motion starts afresh. A link counts as confirmed once it is tracked with
  // reacquire_confirm_in_image of its template in the image: until then it
  // is searched every frame. Runs with alignment "chain" (it fits by it).
  // reacquire_descend: before that fit, each link below the swung one, from
  // the base outwards, takes the best of its own joint cone from its new
  // parent that beats being carried along rigidly and does not lie on the
  // other links' outlines (a link swung back onto its edges still carries a
  // subtree folded wrong, which loses the trial; a template on another
  // link's outline scores as well as on its own).
  bool reacquire = true;
  bool reacquire_descend = true;
  double reacquire_step_deg = 7.0;
  double reacquire_max_bend_deg = 60.0;
  double reacquire_margin_px = 0.25;
  double reacquire_confirm_in_image = 0.95;
  int reacquire_check_every = 1;
  bool two_starts = true;         // the chain fit also from the last poses; the better fit wins
  // The chain fit starts from the grid's best rotations of tracked links
  // (else from the prediction); after a loss of the whole arm it always does,
  // from the recovery grid's.
  bool start_from_grid = false;
  ChainAlignParams chain;
  AlignParams align;
  RefineParams refine = tracker_refine_defaults();
  int refine_rounds = 1;          // contour re-extraction at the refined poses between rounds
  int min_tracked_links = 1;      // fewer: the whole arm is lost and recovery starts
  double lost_after_s = 1.0;      // a link filled this long without a tracked neighbour is lost
  RigParams rig;

  std::string to_json() const;
  static TrackerConfig from_json(const std::string& text, const std::string& where);
  static TrackerConfig from_file(const std::string& path);
};

struct StepTimings {
  double edges_ms = 0, predict_ms = 0, match_ms = 0, align_ms = 0, reacquire_ms = 0, fill_ms = 0, refine_ms = 0, total_ms = 0;
  EngineTimings engine;
};

struct TrackStep {
  int frame = 0;
  std::vector<Pose> poses;          // T_world_link
  Eigen::VectorXd q;                // joint positions (Tracker::joint_names()); empty for a cone-model arm
  std::vector<LinkState> states;
  std::vector<double> scores;       // truncated chamfer of the best template (px); inlier_px when none
  std::vector<int> inliers;
  std::vector<std::vector<ContourSample>> contours;  // each link's template at its final pose (for overlays)
  bool frame_ok = true;             // false: the image could not be used; poses are the prediction
  std::string problem;
  bool recovered = false;           // the recovery search ran this frame
  RigSuggestion rig;
  StepTimings timings;
};

class Tracker {
 public:
  Tracker(const Arm& arm, const Camera& camera, const TrackerConfig& config = {});
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  // T_world_link of every link at the first frame (the known start posture);
  // fps: the frame rate (for lost_after_s).
  void reset(const std::vector<Pose>& T_world_link, int frame = 0, double fps = 30.0);
  // One frame: the image (BGR or grey, the camera's size) and T_world_camera.
  TrackStep step(const cv::Mat& image, const Pose& T_world_camera);

  const TrackerConfig& config() const { return config_; }
  const Arm& arm() const { return arm_; }
  const Camera& camera() const { return camera_; }
  const std::string& device_name() const;
  const std::vector<Pose>& poses() const { return poses_; }
  // The moving joints of a URDF arm, in q's order (empty for a cone-model arm).
  std::vector<std::string> joint_names() const;
  const Eigen::VectorXd& q() const { return q_; }

 private:
  // The arm's posture as the stages change it: the link poses and, for an
  // arm with typed joints, the joint positions they come from.
  struct Posture {
    std::vector<Pose> T;
    Eigen::VectorXd q;
  };
  // The other hypotheses of re-acquisition for one link: its pose in the
  // camera (index 0: where it is) and, with typed joints, the values of its
  // joint group (Kinematics::group_dofs) that give it.
  struct Hypotheses {
    std::vector<Pose> T_cam_link;
    std::vector<Eigen::VectorXd> group_q;
  };
  const Kinematics* kin() const { return arm_.kinematics(); }
  Posture posture_of(const Eigen::VectorXd& q) const;
  Posture predict() const;
  // Where to look for edges (TrackerConfig::edge_roi).
  cv::Rect arm_region(const Pose& T_cam_world, const std::vector<Pose>& T_world_link) const;
  // Scores the grid around each link's prediction; fills best pose/score per link.
  void match(const EdgeResult& edges, const Pose& T_world_cam, const std::vector<Pose>& predicted,
             const ViewpointGrid& grid, std::vector<Pose>& best, std::vector<bool>& tracked,
             std::vector<double>& scores, std::vector<int>& inliers, TrackStep& out, const OcclusionImage* occ);

  // The state test (link_state.cpp): link l at T_world_link still scores
  // as a tracked link (and, for a tube wide enough, along its contour).
  bool sits_well(int l, const Pose& T_world_link, const EdgeResult& edges, const Pose& T_cam_world) const;
  // A template's truncated chamfer score, oriented as the engine's when asked (and the edges have directions).
  ChamferScore chamfer(const std::vector<ContourSample>& samples, const EdgeResult& edges, bool oriented) const;
  // Re-acquisition (see TrackerConfig::reacquire); marks the links it moved
  // in `jumped` and `tracked`, and returns how many.
  int reacquire(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ,
                Posture& posture, std::vector<bool>& tracked, std::vector<bool>& jumped);
  // The joint cones in `cones` (empty for links not searched), scored in one
  // engine call. Per link: each hypothesis' score over the whole template
  // size (a sample outside the image counts as the cone's median score,
  // `outside`; `full` is the guess's template size) and whether it keeps
  // enough inliers.
  struct ConeScores {
    std::vector<std::vector<double>> whole;
    std::vector<std::vector<char>> valid;
    std::vector<double> outside, full;
  };
  ConeScores score_cones(const EdgeResult& edges, const OcclusionImage* occ,
                         const std::vector<std::vector<Pose>>& cones);
  // Link l's joint cone (cone model) or its joint group's range (typed joints).
  Hypotheses joint_hypotheses(const Pose& T_cam_world, const Posture& posture, int l) const;
  // Link l turned to hypothesis h, with everything hanging from it.
  void swing(int l, const Hypotheses& hyps, int h, const Pose& T_world_cam, Posture& posture) const;
  // Where the links other than l and its subtree lie in the image (their
  // samples, widened): a template of l with most of its samples there lies
  // on their outlines, where it scores as well as on its own.
  struct OutlineMask {
    cv::Mat mask;
    bool covers(const std::vector<ContourSample>& tmpl) const;
  };
  OutlineMask outlines_beside(const Pose& T_cam_world, const std::vector<Pose>& poses, int l) const;
  // The chain fit of `poses` on this frame's edges, with the configuration's parameters.
  ChainAlignResult fit_chain(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ,
                             Posture& posture) const;
  // reacquire_descend: the links below l re-aimed in turn, from the base outwards.
  void descend(const EdgeResult& edges, const Pose& T_world_cam, const OcclusionImage* occ, int l,
               Posture& posture);

  Arm arm_;
  Camera camera_;
  TrackerConfig config_;
  EdgeExtractor edges_;
  TemplateEngine engine_;
  std::vector<Pose> poses_, previous_;
  Eigen::VectorXd q_, q_previous_;        // typed joints: the last two frames' joint positions
  Pose T_world_root_ = Pose::Identity();  // typed joints: the root frame (fixed from reset on)
  std::vector<double> untracked_s_;  // time since each link was last tracked (or bridged)
  // Whether each link's pose was found by the image rather than guessed:
  // false from the frame a link is not tracked until re-acquisition's cone
  // search over the whole joint confirms it (a link matched about its
  // filled pose, half out of the image, is not yet confirmed).
  std::vector<bool> confirmed_;
  std::vector<bool> last_tracked_;  // the image gave the link at the last frame (for the prediction)
  std::vector<double> width_m_;  // per link: the tube's width (see oriented_min_width_px)
  int frame_ = 0;
  uint64_t images_id_ = 0;  // names each step's images for the engine (uploaded once a frame)
  bool have_previous_ = false;
  double fps_ = 30.0;
  double ring_angle_deg_ = 0.0;
};

}  // namespace linktrack
