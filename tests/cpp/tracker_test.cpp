// The tracker as a whole: its configuration's JSON round trip and the
// errors a bad file gets, misuse of reset, an unusable frame leaving the
// state alone, the rig suggestion on the shared sample, and a few tracker
// steps on the sample's first frames. Filling and refinement on their own
// are in topology_test.cpp and refine_test.cpp; the loop on synthetic
// sequences (loss, recovery, accuracy) is in tests/python/test_tracker.py.
#include "linktrack/tracker.h"

#include <cmath>
#include <optional>
#include <random>
#include <set>

#include "engine_fixtures.h"
#include "linktrack/error.h"
#include "test_util.h"

namespace linktrack {
namespace {

// A configuration with something changed in every group, so that a field
// the writer or the reader forgets shows up in the round trip.
TrackerConfig changed_config() {
  TrackerConfig c;
  c.device = "cpu";
  c.edges.canny_low = 21.5;
  c.edges.min_segment_px = 9;
  c.engine.min_inliers = 7;
  c.engine.contour.spacing_px = 2.25;
  c.engine.occlusion_downsample = 2;
  c.inlier_px = 7.5;
  static_cast<ViewpointGrid&>(c.grid) = ViewpointGrid{2, 3, 0.75, Pivot::Proximal};
  c.grid.recovery.delta_deg = 6.5;
  c.grid.oriented = true;
  c.prediction.model = MotionModel::Constant;
  c.prediction.damping = 0.3;
  c.states.max_score_px = 3.25;
  c.states.min_oriented_ratio = 0.3;
  c.states.oriented_min_width_px = 12.5;
  c.alignment.method = Alignment::Links;
  c.alignment.start_from_grid = true;
  c.reacquire.enabled = false;
  c.reacquire.step_deg = 6.5;
  c.reacquire.max_bend_deg = 40.0;
  c.reacquire.margin_px = 0.75;
  c.reacquire.confirm_in_image = 0.8;
  c.reacquire.check_every = 3;
  c.alignment.chain.iterations = 4;
  c.alignment.chain.edge_search = false;
  c.alignment.chain.search_deg = 25.0;
  c.alignment.links.prior_px = 0.5;
  c.refine.joint_limits = false;
  c.refine.alpha = 2.5;
  c.refine.skip_consistent = false;
  c.refine.rounds = 2;
  c.states.min_tracked_links = 3;
  c.states.lost_after_s = 0.25;
  c.rig.pitch_max_deg = 60.0;
  return c;
}

TEST(TrackerConfig, JsonRoundTripKeepsEveryField) {
  const TrackerConfig defaults;
  EXPECT_EQ(TrackerConfig::from_json(defaults.to_json(), "defaults").to_json(), defaults.to_json());

  const TrackerConfig c = changed_config();
  const std::string text = c.to_json();
  EXPECT_NE(text, defaults.to_json());
  const TrackerConfig back = TrackerConfig::from_json(text, "changed");
  EXPECT_EQ(back.to_json(), text);
  EXPECT_EQ(back.device, "cpu");
  EXPECT_EQ(back.grid.A, 2);
  EXPECT_EQ(back.grid.B, 3);
  EXPECT_EQ(back.grid.pivot, Pivot::Proximal);
  EXPECT_EQ(back.prediction.model, MotionModel::Constant);
  EXPECT_EQ(back.alignment.method, Alignment::Links);
  EXPECT_TRUE(back.alignment.start_from_grid);
  EXPECT_TRUE(back.grid.oriented);
  EXPECT_DOUBLE_EQ(back.inlier_px, 7.5);
  EXPECT_DOUBLE_EQ(back.grid.recovery.delta_deg, 6.5);
  EXPECT_FALSE(back.refine.joint_limits);
  EXPECT_DOUBLE_EQ(back.refine.alpha, 2.5);
  EXPECT_FALSE(back.refine.skip_consistent);
  EXPECT_DOUBLE_EQ(back.engine.contour.spacing_px, 2.25);
  EXPECT_DOUBLE_EQ(back.states.lost_after_s, 0.25);
  EXPECT_DOUBLE_EQ(back.rig.pitch_max_deg, 60.0);
  EXPECT_FALSE(back.alignment.chain.edge_search);
  EXPECT_DOUBLE_EQ(back.alignment.chain.search_deg, 25.0);
}

TEST(TrackerConfig, MissingKeysKeepTheirDefaults) {
  const TrackerConfig c = TrackerConfig::from_json(R"({"grid": {"A": 1}, "refine": {"beta": 0.5}})", "partial");
  const TrackerConfig d;
  EXPECT_EQ(c.grid.A, 1);
  EXPECT_EQ(c.grid.B, d.grid.B);
  EXPECT_DOUBLE_EQ(c.grid.delta_deg, d.grid.delta_deg);
  EXPECT_DOUBLE_EQ(c.refine.beta, 0.5);
  EXPECT_DOUBLE_EQ(c.refine.alpha, d.refine.alpha);
  EXPECT_EQ(c.prediction.model, d.prediction.model);
  EXPECT_EQ(TrackerConfig::from_json("{}", "empty").to_json(), d.to_json());
}

TEST(TrackerConfig, UnknownKeyIsNamed) {
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"gird": {"A": 1}})", "my.json"), FormatError,
                   "my.json.gird: unknown key");
  // Nested: the path to the key, and the keys that would have been right.
  try {
    TrackerConfig::from_json(R"({"refine": {"alpah": 1.0}})", "my.json");
    ADD_FAILURE() << "expected a FormatError";
  } catch (const FormatError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("my.json.refine.alpah: unknown key"), std::string::npos) << m;
    EXPECT_NE(m.find("alpha"), std::string::npos) << m;
  }
}

TEST(TrackerConfig, WrongTypeIsNamed) {
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"grid": {"A": "four"}})", "c"), FormatError,
                   "c.grid.A: expected an integer");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"states": {"max_score_px": "low"}})", "c"), FormatError,
                   "c.states.max_score_px: expected a number");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"refine": {"joint_limits": 1.5}})", "c"), FormatError,
                   "c.refine.joint_limits: expected true or false");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"prediction": {"motion_model": 3}})", "c"), FormatError,
                   "c.prediction.motion_model: expected \"velocity\", \"constant\"");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"edges": 5})", "c"), FormatError, "c.edges: expected an object");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"grid": {"pivot": "tip"}})", "c"), FormatError, "c.grid.pivot");
}

TEST(TrackerConfig, BadValuesAndFilesAreErrors) {
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"prediction": {"motion_model": "magic"}})", "c"), FormatError,
                   "c.prediction.motion_model");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"alignment": {"method": "Chain"}})", "c"), FormatError,
                   "c.alignment.method: expected \"chain\", \"links\", \"none\", found \"Chain\"");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"states": {"max_score_px": 0}})", "c"), FormatError,
                   "c.states.max_score_px");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"reacquire": {"step_deg": 0}})", "c"), FormatError,
                   "c.reacquire.step_deg");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"reacquire": {"confirm_in_image": 1.5}})", "c"), FormatError,
                   "c.reacquire.confirm_in_image");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"reacquire": {"check_every": -1}})", "c"), FormatError,
                   "c.reacquire.check_every");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"states": {"oriented_min_width_px": -1}})", "c"), FormatError,
                   "c.states.oriented_min_width_px");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"engine": {"occlusion_downsample": 0}})", "c"), FormatError,
                   "c.engine.occlusion_downsample");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"alignment": {"chain": {"search_deg": 0}}})", "c"), FormatError,
                   "c.alignment.chain.search_deg");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"inlier_px": 0})", "c"), FormatError, "c.inlier_px: must be positive");
  EXPECT_THROW_MSG(TrackerConfig::from_json("{\"grid\": ", "c"), FormatError, "c: not valid JSON");
  test::TempDir dir;
  EXPECT_THROW_MSG(TrackerConfig::from_file(dir.path("absent.json")), FileError, "absent.json");
  test::write_text(dir.path("typo.json"), R"({"states": {"lost_after": 2}})");
  EXPECT_THROW_MSG(TrackerConfig::from_file(dir.path("typo.json")), FormatError,
                   "typo.json.states.lost_after: unknown key");
  test::write_text(dir.path("good.json"), changed_config().to_json());
  EXPECT_EQ(TrackerConfig::from_file(dir.path("good.json")).to_json(), changed_config().to_json());
}

// Files of the older flat layout get the key's new place, not "unknown key".
TEST(TrackerConfig, OldKeysNameTheirNewPlace) {
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"lost_after_s": 2})", "c"), FormatError,
                   "c.lost_after_s: renamed: this key is now states.lost_after_s");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"reacquire_step_deg": 5})", "c"), FormatError,
                   "now reacquire.step_deg");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"recovery_grid": {"A": 3}})", "c"), FormatError, "now grid.recovery");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"chain": {"iterations": 3}})", "c"), FormatError, "now alignment.chain");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"engine": {"inlier_px": 6}})", "c"), FormatError,
                   "c.engine.inlier_px: renamed: this key is now inlier_px");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"alignment": "links"})", "c"), FormatError,
                   "c.alignment: expected an object (the older flat key is now alignment.method)");
  EXPECT_THROW_MSG(TrackerConfig::from_json(R"({"reacquire": false})", "c"), FormatError, "now reacquire.enabled");
}

// validate() is public and the Tracker calls it: C++ users get the JSON reader's errors.
TEST(TrackerConfig, TrackerValidatesItsConfiguration) {
  std::mt19937 rng(test::test_seed());
  const Arm arm = test::random_arm(rng, 2);
  const Camera cam = test::test_camera(160, 120, 150.0);
  TrackerConfig c;
  c.validate();
  c.alignment.method = static_cast<Alignment>(7);
  EXPECT_THROW_MSG(Tracker(arm, cam, c), FormatError, "TrackerConfig.alignment.method: expected \"chain\"");
  c = TrackerConfig{};
  c.reacquire.step_deg = -1;
  EXPECT_THROW_MSG(c.validate("mine"), FormatError, "mine.reacquire.step_deg: must be in (0, 90]");
  // A stage's own inlier_px would be ignored by the tracker: an error that names the shared key.
  c = TrackerConfig{};
  c.alignment.chain.inlier_px = 5.0;
  EXPECT_THROW_MSG(Tracker(arm, cam, c), FormatError, "alignment.chain.inlier_px: is TrackerConfig::inlier_px");
  // The shared value reaches every stage.
  c = TrackerConfig{};
  c.inlier_px = 6.5;
  EXPECT_DOUBLE_EQ(c.engine_params().inlier_px, 6.5);
  EXPECT_DOUBLE_EQ(c.chain_params().inlier_px, 6.5);
  EXPECT_DOUBLE_EQ(c.link_params().inlier_px, 6.5);
  EXPECT_DOUBLE_EQ(c.refine_params().inlier_px, 6.5);
  EXPECT_EQ(to_string(Alignment::Links), "links");
}

// Every key is described and named once (tests/python/test_config_docs.py
// holds the table to the JSON and to docs/configuration.md).
TEST(TrackerConfig, EveryKeyIsDescribed) {
  const std::vector<ConfigKey> keys = TrackerConfig::keys();
  std::set<std::string> seen;
  for (const ConfigKey& k : keys) {
    EXPECT_TRUE(seen.insert(k.key).second) << k.key;
    EXPECT_FALSE(k.description.empty()) << k.key;
    EXPECT_FALSE(k.default_json.empty()) << k.key;
    EXPECT_NE(TrackerConfig{}.to_json().find("\"" + k.key.substr(k.key.rfind('.') + 1) + "\""), std::string::npos) << k.key;
  }
  EXPECT_TRUE(seen.count("reacquire.step_deg") && seen.count("grid.recovery.A") && seen.count("inlier_px"));
}

// A chain of random links hanging straight down from the mount, in front of
// a camera that looks at it from the side.
struct HangingArm {
  Arm arm;
  std::vector<Pose> T_world_link;
  Pose T_world_cam = Pose::Identity();

  explicit HangingArm(std::mt19937& rng, int n = 4) : arm(test::random_arm(rng, n)) {
    for (int i = 0; i < n; ++i) {
      Pose T = Pose::Identity();
      T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // link +z = world -z
      T.translation() = Eigen::Vector3d(0, 0, -0.04 - 0.08 * i);
      T_world_link.push_back(T);
    }
    // Camera at y = -0.5 looking along world +y, image down = world -z.
    Eigen::Matrix3d R;
    R.col(0) = Eigen::Vector3d::UnitX();
    R.col(1) = -Eigen::Vector3d::UnitZ();
    R.col(2) = Eigen::Vector3d::UnitY();
    T_world_cam.linear() = R;
    T_world_cam.translation() = Eigen::Vector3d(0, -0.5, -0.16);
  }
};

TEST(Tracker, ResetNeedsOnePosePerLinkAndPositiveFps) {
  std::mt19937 rng(test::test_seed());
  HangingArm scene(rng, 3);
  Tracker tracker(scene.arm, test::test_camera(320, 240, 300.0), TrackerConfig{});
  std::vector<Pose> two(scene.T_world_link.begin(), scene.T_world_link.begin() + 2);
  EXPECT_THROW_MSG(tracker.reset(two), FormatError, "2 poses for an arm of 3 links");
  EXPECT_THROW_MSG(tracker.reset(scene.T_world_link, 0, 0.0), FormatError, "fps");
  tracker.reset(scene.T_world_link, 5, 25.0);
  ASSERT_EQ(tracker.poses().size(), 3u);
  EXPECT_TRUE(tracker.poses()[2].isApprox(scene.T_world_link[2]));
}

TEST(Tracker, UnusableFrameIsReportedAndLeavesTheStateAlone) {
  std::mt19937 rng(test::test_seed());
  HangingArm scene(rng, 4);
  const Camera cam = test::test_camera(320, 240, 300.0);
  Tracker tracker(scene.arm, cam, TrackerConfig{});
  tracker.reset(scene.T_world_link, 10, 30.0);
  const cv::Mat bad[] = {cv::Mat(), cv::Mat(240, 320, CV_8UC3, cv::Scalar(0, 0, 0)),
                         cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)), cv::Mat(100, 100, CV_8UC3, cv::Scalar(9, 200, 40))};
  int frame = 10;
  for (const cv::Mat& image : bad) {
    SCOPED_TRACE("image " + std::to_string(image.cols) + "x" + std::to_string(image.rows));
    const TrackStep s = tracker.step(image, scene.T_world_cam);
    EXPECT_FALSE(s.frame_ok);
    EXPECT_FALSE(s.problem.empty());
    EXPECT_EQ(s.frame, frame++);
    ASSERT_EQ(s.states.size(), 4u);
    ASSERT_EQ(s.poses.size(), 4u);
    for (int l = 0; l < 4; ++l) {
      EXPECT_NE(s.states[l], LinkState::Tracked);
      EXPECT_EQ(s.inliers[l], 0);
      // No motion seen yet: the prediction is the start posture, and it stays.
      EXPECT_LT(translation_distance(s.poses[l], scene.T_world_link[l]), 1e-12);
      EXPECT_LT(translation_distance(tracker.poses()[l], scene.T_world_link[l]), 1e-12);
      EXPECT_LT(rotation_angle(tracker.poses()[l], scene.T_world_link[l]), 1e-12);
    }
  }
}

// The shared sample (640 x 480, 60 frames, 8 links), or nothing.
std::optional<Sequence> sample() {
  const std::string shared = test::shared_dir();
  if (shared.empty()) return std::nullopt;
  return Sequence::open(shared + "/data/sample-snake8");
}

TEST(TrackerRig, SuggestionStaysWithinLimitsAndSeesTheSampleArm) {
  const auto seq = sample();
  if (!seq) GTEST_SKIP() << "../shared is absent: the sample sequence cannot be checked";
  ASSERT_TRUE(seq->has_ground_truth());
  std::vector<Pose> truth;
  for (int l = 0; l < seq->arm().num_links(); ++l) truth.push_back(seq->ground_truth()[l][0]);
  const RigParams rig;
  for (double current : {0.0, 90.0, -135.0}) {
    SCOPED_TRACE("current ring angle " + std::to_string(current));
    const RigSuggestion s = suggest_rig(seq->arm(), truth, seq->camera(), rig, current);
    // 15 of the 16 joint points in view whatever the current angle.
    EXPECT_NEAR(s.in_view_fraction, 15.0 / 16.0, 1e-12);
  }
  // A narrow pitch range clamps the pitch (the arm hangs ~35 deg below the ring).
  RigParams flat = rig;
  flat.pitch_min_deg = -5.0;
  flat.pitch_max_deg = 5.0;
  const RigSuggestion s = suggest_rig(seq->arm(), truth, seq->camera(), flat, 0.0);
  EXPECT_DOUBLE_EQ(s.pitch_deg, 5.0);
}

// A straight two-link arm hanging from the origin, swayed towards world +x:
// seen side-on its sway shows best, so the camera goes to the ring angle
// +90 or -90 degrees (the one nearer the current angle) and pitches to
// centre the arm; a pitch range that forbids that loses the arm from view.
TEST(TrackerRig, SuggestionOfAHandMadePosture) {
  const Arm arm = test::cylinder_chain(2, 0.1f, 30.0);
  const Eigen::Vector3d d = Eigen::Vector3d(0.3, 0, -1).normalized();
  std::vector<Pose> T(2, Pose::Identity());
  for (int l = 0; l < 2; ++l) {
    T[l].linear() = rotation_between(Eigen::Vector3d::UnitZ(), d);
    T[l].translation() = (0.05 + 0.1 * l) * d;  // proximal at 0.1 l along d
  }
  const Camera cam = test::test_camera(640, 480, 500.0);
  const RigParams rig;
  const Eigen::Vector3d centre = 0.1 * d;  // the mean of the joint points 0, 0.1 d, 0.1 d, 0.2 d
  const double pitch = std::atan2(rig.ring_height_m - centre.z(), std::hypot(centre.x(), rig.ring_radius_m)) * 180 / M_PI;
  for (double current : {60.0, -60.0}) {
    SCOPED_TRACE("current ring angle " + std::to_string(current));
    const RigSuggestion s = suggest_rig(arm, T, cam, rig, current);
    EXPECT_NEAR(s.ring_angle_deg, current > 0 ? 90.0 : -90.0, 1e-9);
    EXPECT_NEAR(s.pitch_deg, pitch, 1e-9);
    EXPECT_NEAR(s.in_view_fraction, 1.0, 1e-12);
  }
  RigParams steep = rig;
  steep.pitch_min_deg = 60.0;
  const RigSuggestion s = suggest_rig(arm, T, cam, steep, 60.0);
  EXPECT_DOUBLE_EQ(s.pitch_deg, 60.0);
  EXPECT_EQ(s.in_view_fraction, 0.0);
}

TEST(TrackerStep, SampleFirstFramesKeepTheBaseLinkOnTheTruth) {
  const auto seq = sample();
  if (!seq) GTEST_SKIP() << "../shared is absent: the sample sequence cannot be checked";
  Tracker tracker(seq->arm(), seq->camera(), TrackerConfig{});
  tracker.reset(seq->initial_poses(), 0, seq->fps());
  const int n = seq->arm().num_links();
  for (int f = 0; f < 6; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const TrackStep s = tracker.step(seq->image(f), seq->camera_poses()[f]);
    EXPECT_TRUE(s.frame_ok) << s.problem;
    EXPECT_EQ(s.frame, f);
    ASSERT_EQ(static_cast<int>(s.poses.size()), n);
    ASSERT_EQ(static_cast<int>(s.states.size()), n);
    ASSERT_EQ(static_cast<int>(s.scores.size()), n);
    ASSERT_EQ(static_cast<int>(s.inliers.size()), n);
    // Measured (default configuration) at 5b66014 / 0194c6d: link0 within 0.8 / 0.5 mm and
    // 0.8 / 0.7 deg of the truth over these frames; links 0-3 within 1.1 / 0.9 mm, the free end off
    // by up to 55 / 27 mm.
    EXPECT_EQ(s.states[0], LinkState::Tracked);
    EXPECT_LT(1000 * translation_distance(s.poses[0], seq->ground_truth()[0][f]), 3.0);
    EXPECT_LT(rotation_angle(s.poses[0], seq->ground_truth()[0][f]) * 180.0 / M_PI, 3.0);
    EXPECT_GT(s.timings.total_ms, 0.0);
    EXPECT_GT(s.rig.in_view_fraction, 0.5);
  }
}

}  // namespace
}  // namespace linktrack
