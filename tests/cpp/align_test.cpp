// The fits after the grid search on their own, against known answers: the
// chain fit (align_chain) and the per-link alignment (align_link) started
// near a known posture on the edges of that posture's own contours come
// back to it, stay on it when started there, keep the chain closed, and
// reject bad parameters. close_chain's geometry is checked by hand.
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "engine_fixtures.h"
#include "linktrack/align.h"
#include "linktrack/chain_align.h"
#include "linktrack/error.h"
#include "linktrack/topology.h"
#include "test_util.h"

namespace linktrack {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A chain of cylinders hanging down the image of a camera that looks along
// world +z, bent in the image plane (bends about the optical axis are what
// one view fixes best), and the distance image of its true contours.
struct ChainScene {
  Arm arm = test::cylinder_chain(4, 0.08f, 40.0);
  Camera cam = test::test_camera(640, 480, 600.0);
  Pose T_world_cam = Pose::Identity();
  std::vector<Pose> truth;
  TemplateEngine engine{arm, cam, EngineParams{}, "cpu"};
  cv::Mat distance;

  explicit ChainScene(const std::vector<double>& bends_deg) {
    T_world_cam.translation() = Eigen::Vector3d(0.0, 0.16, -0.75);  // the arm across the image's middle
    truth = posture(bends_deg);
    cv::Mat edges(cam.height(), cam.width(), CV_8U, cv::Scalar(255));
    for (int l = 0; l < arm.num_links(); ++l) {
      const auto t = engine.make_template(l, T_world_cam.inverse() * truth[l]);
      for (size_t k = 0; k < t.size(); ++k) {
        const cv::Point2f a(t[k].px.x(), t[k].px.y());
        cv::line(edges, a, a, cv::Scalar(0));
        if (k + 1 < t.size() && (t[k + 1].px - t[k].px).norm() < 8.f)
          cv::line(edges, a, cv::Point2f(t[k + 1].px.x(), t[k + 1].px.y()), cv::Scalar(0));
      }
    }
    cv::distanceTransform(edges, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::min(distance, 50.0, distance);
  }
  // Link i turned bends_deg[i] about world z from its parent (the base from straight down), joints closed.
  std::vector<Pose> posture(const std::vector<double>& bends_deg) const {
    std::vector<Pose> T(arm.num_links(), Pose::Identity());
    const Eigen::Matrix3d down = rotation_between(Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY());
    for (int i : arm.order()) {
      const int p = arm.parent_link(i);
      const Eigen::Matrix3d turn = Eigen::AngleAxisd(bends_deg[i] * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      T[i].linear() = turn * (p < 0 ? down : T[p].linear());
      const Eigen::Vector3d at = p < 0 ? arm.base_world() : Eigen::Vector3d(T[p] * arm.links()[p].distal);
      T[i].translation() = at - T[i].linear() * arm.links()[i].proximal;
    }
    return T;
  }
  // The largest distance (px) of a link's distal point from the truth's, in
  // the image (the depth of a tube seen from the side is what one view fixes least).
  double worst_end_px(const std::vector<Pose>& T) const {
    double worst = 0;
    const Pose T_cam_world = T_world_cam.inverse();
    for (int i = 0; i < arm.num_links(); ++i)
      worst = std::max(worst, (cam.project_pinhole(T_cam_world * (T[i] * arm.links()[i].distal)) -
                               cam.project_pinhole(T_cam_world * (truth[i] * arm.links()[i].distal))).norm());
    return worst;
  }
  // The largest distance (mm) of a link's distal point from the truth.
  double worst_end_mm(const std::vector<Pose>& T) const {
    double worst = 0;
    for (int i = 0; i < arm.num_links(); ++i)
      worst = std::max(worst, 1e3 * (T[i] * arm.links()[i].distal - truth[i] * arm.links()[i].distal).norm());
    return worst;
  }
};

const std::vector<double> kBends{10.0, -15.0, 20.0, -10.0};

TEST(ChainAlign, ComesBackToTheTruthFromAPerturbedStart) {
  ChainScene s(kBends);
  std::mt19937 rng(test::test_seed() + 41);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial) + ", seed " + std::to_string(test::test_seed()));
    // Each link's direction off by 1.5-2 degrees in the image plane, as the
    // grid leaves it (each link's own error, not summed down the chain).
    std::vector<double> off = kBends;
    double prev = 0;
    for (double& b : off) {
      const double d = (u(rng) < 0 ? -1 : 1) * (1.5 + 0.25 * (u(rng) + 1));
      b += d - prev;
      prev = d;
    }
    std::vector<Pose> T = s.posture(off);
    const double start_px = s.worst_end_px(T);
    ASSERT_GT(start_px, 1.5);  // a start the fit has to correct
    const ChainAlignResult r = align_chain(s.engine, s.arm, s.T_world_cam, s.distance, T);
    EXPECT_LT(s.worst_end_px(T), 0.6) << "from " << start_px << " px";
    EXPECT_LT(r.cost_after, r.cost_before);
    for (double score : r.link_scores) EXPECT_LT(score, 0.5);  // px: the samples on their edges
    for (bool used : r.used) EXPECT_TRUE(used);
    for (double gap : joint_gaps(s.arm, T)) EXPECT_LT(gap, 1e-9);  // closed by construction
  }
}

TEST(ChainAlign, StaysAtTheTruth) {
  ChainScene s(kBends);
  std::vector<Pose> T = s.truth;
  const ChainAlignResult r = align_chain(s.engine, s.arm, s.T_world_cam, s.distance, T);
  EXPECT_LT(s.worst_end_mm(T), 0.5);
  ASSERT_EQ(r.link_scores.size(), 4u);
  for (double score : r.link_scores) EXPECT_LT(score, 0.5);
}

TEST(ChainAlign, LinksOutOfTheImageDoNotPull) {
  ChainScene s(kBends);
  // The whole arm behind the camera: no link has samples, nothing moves.
  Pose away = s.T_world_cam;
  away.translation().z() += 2.0;
  std::vector<Pose> T = s.truth;
  const ChainAlignResult r = align_chain(s.engine, s.arm, away, s.distance, T);
  for (bool used : r.used) EXPECT_FALSE(used);
  EXPECT_LT(s.worst_end_mm(T), 1e-6);
}

TEST(ChainAlign, BadParametersAreErrors) {
  ChainScene s(kBends);
  std::vector<Pose> T = s.truth;
  ChainAlignParams p;
  p.search_deg = 0.0;
  EXPECT_THROW_MSG(align_chain(s.engine, s.arm, s.T_world_cam, s.distance, T, p), FormatError, "search_deg");
  std::vector<Pose> three(3, Pose::Identity());
  EXPECT_THROW_MSG(align_chain(s.engine, s.arm, s.T_world_cam, s.distance, three), FormatError,
                   "3 poses for an arm of 4 links");
}

TEST(CloseChain, PutsEachChildOnItsParentsDistalPoint) {
  ChainScene s(kBends);
  std::vector<Pose> T = s.truth;
  // Links moved off their joints but keeping their rotations: close_chain rebuilds the truth.
  for (int i = 1; i < 4; ++i) T[i].translation() += Eigen::Vector3d(0.01 * i, -0.02, 0.005);
  const std::vector<Pose> closed = close_chain(s.arm, T);
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(translation_distance(closed[i], s.truth[i]), 1e-12) << "link " << i;
    EXPECT_LT(rotation_angle(closed[i], s.truth[i]), 1e-12) << "link " << i;
  }
}

// One link alone, seen from the side: a tube's roll about its own axis is
// not in its outline, so the checks are its axis and its position.
TEST(AlignLink, ComesBackToTheTruthFromAPerturbedStart) {
  ChainScene s(kBends);
  const int l = 1;
  const Pose truth = s.T_world_cam.inverse() * s.truth[l];
  std::mt19937 rng(test::test_seed() + 42);
  for (int trial = 0; trial < 3; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial) + ", seed " + std::to_string(test::test_seed()));
    const Pose start = test::perturb(rng, truth, 2.0, 2.0);
    const AlignResult r = align_link(s.engine, l, s.distance, start);
    // The axis in the image plane (its tilt towards the camera only foreshortens the outline).
    const Eigen::Vector2d axis = r.T_cam_link.linear().col(2).head<2>().normalized(),
                          true_axis = truth.linear().col(2).head<2>().normalized();
    EXPECT_LT(std::acos(std::min(1.0, axis.dot(true_axis))) / kDeg, 0.5);
    // Depth is what one view fixes least: the image-plane position is held tighter.
    const Eigen::Vector3d d = r.T_cam_link.translation() - truth.translation();
    EXPECT_LT(1e3 * d.head<2>().norm(), 0.75);
    EXPECT_LT(1e3 * std::abs(d.z()), 6.0);
    EXPECT_LT(r.score_after, r.score_before);
    EXPECT_LT(r.score_after, 0.6);
    EXPECT_GT(r.inliers, r.samples / 2);
  }
}

TEST(AlignLink, StaysAtTheTruth) {
  ChainScene s(kBends);
  const Pose truth = s.T_world_cam.inverse() * s.truth[2];
  const AlignResult r = align_link(s.engine, 2, s.distance, truth);
  EXPECT_LT(1e3 * translation_distance(r.T_cam_link, truth), 0.5);
  EXPECT_LT(r.score_after, 0.5);
  EXPECT_EQ(r.inliers, r.samples);
}

}  // namespace
}  // namespace linktrack
