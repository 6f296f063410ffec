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
#include "linktrack/tracker_config.h"
#include "linktrack/viewpoints.h"

namespace linktrack {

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
  // fps: the frame rate (for StateConfig::lost_after_s).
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
  // Where to look for edges (EdgeConfig::roi).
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
  // Re-acquisition (ReacquireConfig); marks the links it moved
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
  // ReacquireConfig::descend: the links below l re-aimed in turn, from the base outwards.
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
  std::vector<double> width_m_;  // per link: the tube's width (see StateConfig::oriented_min_width_px)
  int frame_ = 0;
  uint64_t images_id_ = 0;  // names each step's images for the engine (uploaded once a frame)
  bool have_previous_ = false;
  double fps_ = 30.0;
  double ring_angle_deg_ = 0.0;
};

}  // namespace linktrack
