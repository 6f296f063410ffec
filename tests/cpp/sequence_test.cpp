// TUM trajectories, sequences in the shared format (the independent sample
// and one written here), tracking output, and bad sequence input.
#include "linktrack/sequence.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "linktrack/error.h"
#include "linktrack/tum.h"
#include "test_util.h"

namespace linktrack {
namespace {

namespace fs = std::filesystem;

TEST(Tum, RoundTripAndComments) {
  test::TempDir t;
  Pose a = Pose::Identity();
  a.translate(Eigen::Vector3d(1, 2, 3));
  a.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  write_tum(t.path("x.txt"), {0, 5}, {a, Pose::Identity()}, 30.0, "test");
  auto m = read_tum(t.path("x.txt"), 30.0);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_TRUE(m.at(0).isApprox(a, 1e-8));
  EXPECT_TRUE(m.count(5));
}

TEST(TumBadInput, ShortLineAndNonNumeric) {
  test::TempDir t;
  test::write_text(t.path("short.txt"), "# c\n0.0 1 2 3 0 0 0 1\n0.033333 1 2 3 0 0 1\n");
  EXPECT_THROW_MSG(read_tum(t.path("short.txt"), 30), FormatError,
                   "short.txt: line 3: expected 8 fields (timestamp tx ty tz qx qy qz qw), found 7");
  test::write_text(t.path("nan.txt"), "0.0 1 2 abc 0 0 0 1\n");
  EXPECT_THROW_MSG(read_tum(t.path("nan.txt"), 30), FormatError, "nan.txt: line 1: field 4 'abc' is not a number");
  test::write_text(t.path("dup.txt"), "0.0 1 2 3 0 0 0 1\n0.001 1 2 3 0 0 0 1\n");
  EXPECT_THROW_MSG(read_tum(t.path("dup.txt"), 30), FormatError, "a second pose for frame 0");
  test::write_text(t.path("zq.txt"), "0.0 1 2 3 0 0 0 0\n");
  EXPECT_THROW_MSG(read_tum(t.path("zq.txt"), 30), FormatError, "quaternion (qx qy qz qw) has length 0,");
  test::write_text(t.path("far.txt"), "1e300 1 2 3 0 0 0 1\n");
  EXPECT_THROW_MSG(read_tum(t.path("far.txt"), 30), FormatError, "far.txt: line 1: timestamp 1e300 is past frame");
  test::write_text(t.path("bigq.txt"), "0 1 2 3 1e200 1e200 1e200 1e200\n");
  EXPECT_THROW_MSG(read_tum(t.path("bigq.txt"), 30), FormatError, "bigq.txt: line 1: quaternion (qx qy qz qw) has length 2e+200");
}

// The independent sample: arm, meshes, camera, poses, ground truth, images.
TEST(SampleSequence, LoadsAndIsConsistent) {
  const std::string shared = test::shared_dir();
  if (shared.empty()) GTEST_SKIP() << "../shared is absent: the sample sequence cannot be checked";
  const std::string dir = shared + "/data/sample-snake8";
  Sequence s = Sequence::open(dir);
  EXPECT_EQ(s.arm().num_links(), 8);
  EXPECT_EQ(s.frames(), 60);
  EXPECT_EQ(s.camera().width(), 640);
  EXPECT_EQ(static_cast<int>(s.camera_poses().size()), s.frames());
  ASSERT_TRUE(s.has_ground_truth());
  for (const Link& l : s.arm().links()) EXPECT_GT(l.mesh->triangles().size(), 500u);
  const Arm& arm = s.arm();
  for (int l = 0; l < arm.num_links(); ++l)
    EXPECT_LT((s.ground_truth()[l][0].matrix() - s.initial_poses()[l].matrix()).cwiseAbs().maxCoeff(), 1e-6)
        << "frame 0 ground truth differs from the initial pose of " << arm.links()[l].name;
  // Joints hold at every frame: parent distal meets child proximal within 1 mm.
  for (int f = 0; f < s.frames(); ++f)
    for (const Joint& j : arm.joints()) {
      Eigen::Vector3d d = s.ground_truth()[j.parent][f] * arm.links()[j.parent].distal;
      Eigen::Vector3d p = s.ground_truth()[j.child][f] * arm.links()[j.child].proximal;
      EXPECT_LT((d - p).norm(), 1e-3) << "frame " << f << " joint " << j.parent << "-" << j.child;
    }
  // The base link's proximal point sits at the mount.
  const int b = arm.base_link();
  EXPECT_LT((s.ground_truth()[b][30] * arm.links()[b].proximal - arm.base_world()).norm(), 1e-3);
  cv::Mat im = s.image(59);
  EXPECT_EQ(im.cols, 640);
  EXPECT_EQ(im.rows, 480);
  EXPECT_EQ(im.type(), CV_8UC3);
}

// A small sequence written by write_sequence, for the bad-input tests.
struct TinySequence {
  test::TempDir t;
  Arm arm;
  TinySequence(int frames = 3, int w = 64, int h = 48) {
    test::write_bytes(t.path("seq/arm/meshes/cube.stl"), test::binary_stl(test::cube_corners(0.05f)));
    test::write_text(t.path("seq/arm/arm.json"),
                     R"({"format": "linkarm/1", "links": [{"name": "a", "mesh": "meshes/cube.stl",
                     "proximal": [0,0,0], "distal": [0,0,0.05]}], "joints": [], "base": {"link": "a", "world": [0,0,0]}})");
    arm = Arm::from_json(t.path("seq/arm/arm.json"));
    SequenceData d;
    d.arm = &arm;
    Eigen::Matrix3d K;
    K << 50, 0, 31.5, 0, 50, 23.5, 0, 0, 1;
    d.camera = Camera(K, {}, w, h);
    d.camera_poses.assign(frames, Pose::Identity());
    d.initial_poses = {Pose::Identity()};
    d.ground_truth = {std::vector<Pose>(frames, Pose::Identity())};
    write_sequence(t.path("seq"), d);
    for (int i = 0; i < frames; ++i)
      cv::imwrite(t.path("seq/rgb/" + frame_file_name(i, "png")), cv::Mat(h, w, CV_8UC3, cv::Scalar(10, 20, 30)));
  }
  std::string dir() const { return t.path("seq"); }
};

TEST(Sequence, WrittenSequenceLoads) {
  TinySequence s;
  Sequence q = Sequence::open(s.dir());
  EXPECT_EQ(q.frames(), 3);
  EXPECT_EQ(q.image(2).at<cv::Vec3b>(0, 0)[2], 30);
}

TEST(SequenceBadInput, MissingImageIsThatFramesProblem) {
  TinySequence s;
  fs::remove(s.dir() + "/rgb/000001.png");
  Sequence q = Sequence::open(s.dir());
  EXPECT_EQ(q.image(2).at<cv::Vec3b>(0, 0)[2], 30);
  EXPECT_THROW_MSG(q.image(1), FileError, "000001.png: image not found");
}

TEST(SequenceBadInput, MissingFirstImageOpensAtTheNext) {
  TinySequence s;
  fs::remove(s.dir() + "/rgb/000000.png");
  Sequence q = Sequence::open(s.dir());
  EXPECT_THROW_MSG(q.image(0), FileError, "000000.png: image not found");
  cv::imwrite(s.dir() + "/rgb/000001.png", cv::Mat(10, 12, CV_8UC3));
  EXPECT_THROW_MSG(Sequence::open(s.dir()), FormatError, "000001.png: image is 12x10");
}

TEST(SequenceBadInput, NoImageAtAll) {
  TinySequence s;
  for (int i = 0; i < 3; ++i) fs::remove(s.dir() + "/rgb/" + frame_file_name(i, "png"));
  EXPECT_THROW_MSG(Sequence::open(s.dir()), FileError, "no frame image");
}

TEST(SequenceBadInput, WrongImageSize) {
  TinySequence s;
  cv::imwrite(s.dir() + "/rgb/000000.png", cv::Mat(10, 12, CV_8UC3));
  EXPECT_THROW_MSG(Sequence::open(s.dir()), FormatError, "000000.png: image is 12x10, the camera in sequence.json is 64x48");
  cv::imwrite(s.dir() + "/rgb/000000.png", cv::Mat(48, 64, CV_8UC3));
  cv::imwrite(s.dir() + "/rgb/000002.png", cv::Mat(5, 5, CV_8UC3));
  Sequence q = Sequence::open(s.dir());
  EXPECT_THROW_MSG(q.image(2), FormatError, "image is 5x5");
}

TEST(SequenceBadInput, MissingCameraPoseAndWrongFormat) {
  TinySequence s;
  test::write_text(s.dir() + "/camera_poses.txt", "0.0 0 0 0 0 0 0 1\n");
  EXPECT_THROW_MSG(Sequence::open(s.dir()), FormatError, "camera_poses.txt: no pose for frame 1");
  test::write_text(s.dir() + "/sequence.json", R"({"format": "linkseq/2"})");
  EXPECT_THROW_MSG(Sequence::open(s.dir()), FormatError, "format: expected \"linkseq/1\"");
}

TEST(TrackingOutput, RoundTrip) {
  test::TempDir t;
  TrackingOutput o;
  o.link_names = {"a", "b"};
  o.frames = {0, 1};
  o.poses = {{Pose::Identity(), Pose::Identity()}, {Pose::Identity(), Pose::Identity()}};
  o.status = {{0, "a", LinkState::Tracked, 1.25, 40}, {0, "b", LinkState::Filled, 0, 0}};
  test::write_text(t.path("out/notes.md"), "mine");
  write_tracking_output(t.path("out"), o, 30.0);
  TrackingResult r = read_tracking_output(t.path("out"), 30.0);
  EXPECT_EQ(r.poses.size(), 2u);
  ASSERT_EQ(r.status.size(), 2u);
  EXPECT_EQ(r.status[1].state, LinkState::Filled);
  EXPECT_DOUBLE_EQ(r.status[0].score, 1.25);
  EXPECT_TRUE(fs::exists(t.path("out/notes.md")));  // other files are left alone
}

}  // namespace
}  // namespace linktrack
