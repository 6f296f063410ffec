// Topology filling: middle links between known ones, runs of unknown links,
// free ends, the base, a whole unknown arm, a tree, and joint limits; on
// synthetic chains (link frames off the mesh centre) and the sample's ground truth.
#include "linktrack/topology.h"

#include <chrono>
#include <cstdio>
#include <random>

#include "engine_fixtures.h"
#include "linktrack/error.h"
#include "linktrack/sequence.h"
#include "test_util.h"

namespace linktrack {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A chain (or tree, by `parents`) of links whose frame is off the joint line:
// proximal (0.01, 0.005, -0.03), distal (0.01, 0.005, 0.05).
Arm offset_arm(const std::vector<int>& parents, double max_bend_deg = 30.0) {
  auto mesh = std::make_shared<const Mesh>(test::cylinder(0.012f, 0.08f, 8));
  std::vector<Link> links;
  std::vector<Joint> joints;
  for (size_t i = 0; i < parents.size(); ++i) {
    Link l;
    l.name = "l" + std::to_string(i);
    l.mesh = mesh;
    l.proximal = Eigen::Vector3d(0.01, 0.005, -0.03);
    l.distal = Eigen::Vector3d(0.01, 0.005, 0.05);
    links.push_back(l);
    if (parents[i] >= 0) joints.push_back({parents[i], static_cast<int>(i), max_bend_deg});
  }
  return Arm::from_parts("offset", std::move(links), std::move(joints), 0, Eigen::Vector3d(0.0, 0.0, -0.05),
                         "offset arm");
}

std::vector<int> chain(int n) {
  std::vector<int> p(n);
  for (int i = 0; i < n; ++i) p[i] = i - 1;
  return p;
}

// A posture with every bend below `bend_deg` and random rolls, each link
// attached exactly to its parent (or the mount).
std::vector<Pose> random_posture(const Arm& arm, std::mt19937& rng, double bend_deg) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Pose> T(arm.num_links());
  for (int i : arm.order()) {
    const Link& l = arm.links()[i];
    const int p = arm.parent_link(i);
    Eigen::Matrix3d R;
    Eigen::Vector3d anchor;
    if (p < 0) {
      R = Eigen::AngleAxisd(M_PI * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
      anchor = arm.base_world();
    } else {
      Eigen::Vector3d bend_axis = l.axis().cross(Eigen::Vector3d(u(rng), u(rng), u(rng))).normalized();
      const double bend = bend_deg * kDeg * (0.2 + 0.8 * std::abs(u(rng)));
      R = T[p].linear() * Eigen::AngleAxisd(bend, bend_axis).toRotationMatrix() *
          Eigen::AngleAxisd(M_PI * u(rng), l.axis()).toRotationMatrix();
      anchor = T[p] * arm.links()[p].distal;
    }
    T[i].setIdentity();
    T[i].linear() = R;
    T[i].translation() = anchor - R * l.proximal;
  }
  return T;
}

Eigen::Vector3d axis_w(const Arm& arm, const std::vector<Pose>& T, int i) {
  return T[i].linear() * arm.links()[i].axis();
}
double axis_angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}
Eigen::Vector3d distal_w(const Arm& arm, const std::vector<Pose>& T, int i) { return T[i] * arm.links()[i].distal; }
Eigen::Vector3d proximal_w(const Arm& arm, const std::vector<Pose>& T, int i) {
  return T[i] * arm.links()[i].proximal;
}

double max_of(const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); }

TEST(Topology, GapsAndBendsOfAnExactPosture) {
  std::mt19937 rng(test::test_seed());
  Arm arm = offset_arm(chain(6));
  auto T = random_posture(arm, rng, 25.0);
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-12);
  EXPECT_LT(mount_gap(arm, T), 1e-12);
  auto bends = joint_bends_deg(arm, T);
  ASSERT_EQ(bends.size(), 5u);
  for (double b : bends) EXPECT_LE(b, 25.0 + 1e-9);
  // A link moved by 2 mm opens both its joints by 2 mm.
  T[2].translation() += Eigen::Vector3d(0.002, 0, 0);
  auto g = joint_gaps(arm, T);
  EXPECT_NEAR(g[1], 0.002, 1e-12);
  EXPECT_NEAR(g[2], 0.002, 1e-12);
  EXPECT_NEAR(g[0], 0.0, 1e-12);
}

TEST(Topology, RunOfUnknownLinksClosesTheGapsWithinLimits) {
  // The prediction a tracker has: the truth moved by up to 15 degrees / 15 mm per link.
  std::mt19937 rng(test::test_seed() + 1);
  Arm arm = offset_arm(chain(8));
  for (int trial = 0; trial < 20; ++trial) {
    auto truth = random_posture(arm, rng, 25.0);
    auto predicted = truth;
    for (auto& P : predicted) P = test::perturb(rng, P, 15.0, 15.0);
    std::vector<bool> known(8, true);
    known[2] = known[3] = known[4] = false;
    std::vector<Pose> T = truth;
    for (int i = 2; i <= 4; ++i) T[i] = predicted[i];
    fill_topology(arm, known, predicted, T);
    EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-4) << "trial " << trial;
    for (double b : joint_bends_deg(arm, T)) EXPECT_LE(b, 30.0 + 1e-6) << "trial " << trial;
    for (int i : {0, 1, 5, 6, 7}) EXPECT_TRUE(T[i].isApprox(truth[i], 0.0)) << "known link " << i << " changed";
  }
}

TEST(Topology, RunFromAnUnrelatedPredictionStaysWithinLimits) {
  // A prediction that has nothing to do with the truth (a lost arm): the
  // limits always hold; the gaps close in all but rare cases where the cones
  // close off the start's basin (measured: about 1 trial in 100).
  std::mt19937 rng(test::test_seed() + 11);
  Arm arm = offset_arm(chain(8));
  int closed = 0;
  const int trials = 50;
  for (int trial = 0; trial < trials; ++trial) {
    auto truth = random_posture(arm, rng, 25.0);
    auto predicted = random_posture(arm, rng, 25.0);
    std::vector<bool> known(8, true);
    known[2] = known[3] = known[4] = false;
    std::vector<Pose> T = truth;
    fill_topology(arm, known, predicted, T);
    closed += max_of(joint_gaps(arm, T)) < 1e-4;
    for (double b : joint_bends_deg(arm, T)) EXPECT_LE(b, 30.0 + 1e-6) << "trial " << trial;
  }
  EXPECT_GE(closed, trials * 9 / 10);
}

TEST(Topology, MiddleLinkBetweenKnownNeighboursIsExact) {
  std::mt19937 rng(test::test_seed() + 2);
  Arm arm = offset_arm(chain(5));
  auto truth = random_posture(arm, rng, 25.0);
  auto predicted = truth;
  for (auto& P : predicted) P = test::perturb(rng, P, 10.0, 10.0);
  std::vector<bool> known(5, true);
  known[2] = false;
  auto T = truth;
  T[2] = Pose::Identity();
  fill_topology(arm, known, predicted, T);
  // One link between two known ones has its axis fixed by its two joint points.
  EXPECT_LT((proximal_w(arm, T, 2) - proximal_w(arm, truth, 2)).norm(), 1e-9);
  EXPECT_LT((distal_w(arm, T, 2) - distal_w(arm, truth, 2)).norm(), 1e-5);
  EXPECT_LT(axis_angle_deg(axis_w(arm, T, 2), axis_w(arm, truth, 2)), 0.01);
}

TEST(Topology, FreeEndFollowsPredictedBendsOfTheMovedParent) {
  std::mt19937 rng(test::test_seed() + 3);
  Arm arm = offset_arm(chain(8));
  auto predicted = random_posture(arm, rng, 20.0);
  // The truth: the whole arm turned by 15 degrees about the mount, so the
  // bends are the predicted ones but every world pose moved.
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d(1, 2, 0).normalized()).toRotationMatrix();
  turn.translation() = arm.base_world() - turn.linear() * arm.base_world();
  std::vector<Pose> truth;
  for (const Pose& P : predicted) truth.push_back(turn * P);
  std::vector<bool> known(8, true);
  known[5] = known[6] = known[7] = false;
  auto T = truth;
  for (int i = 5; i < 8; ++i) T[i] = predicted[i];  // the old world poses
  fill_topology(arm, known, predicted, T);
  for (int i = 5; i < 8; ++i) {
    EXPECT_LT((proximal_w(arm, T, i) - proximal_w(arm, truth, i)).norm(), 1e-9) << i;
    EXPECT_LT((distal_w(arm, T, i) - distal_w(arm, truth, i)).norm(), 1e-9) << i;
    // Better than holding the old world pose.
    EXPECT_LT(translation_distance(T[i], truth[i]), 0.2 * translation_distance(predicted[i], truth[i])) << i;
    EXPECT_LT(rotation_angle(T[i], truth[i]), rotation_angle(predicted[i], truth[i])) << i;
  }
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-9);
}

TEST(Topology, UnknownBaseKeepsItsProximalAtTheMount) {
  std::mt19937 rng(test::test_seed() + 4);
  Arm arm = offset_arm(chain(4));
  auto truth = random_posture(arm, rng, 25.0);
  auto predicted = truth;
  for (auto& P : predicted) P = test::perturb(rng, P, 8.0, 5.0);
  std::vector<bool> known = {false, true, true, true};
  auto T = truth;
  T[0] = predicted[0];
  fill_topology(arm, known, predicted, T);
  EXPECT_LT(mount_gap(arm, T), 1e-12);
  EXPECT_LT(joint_gaps(arm, T)[0], 1e-5);
  EXPECT_LT(axis_angle_deg(axis_w(arm, T, 0), axis_w(arm, truth, 0)), 0.01);
}

TEST(Topology, AllUnknownIsThePredictionReattachedToTheMount) {
  std::mt19937 rng(test::test_seed() + 5);
  Arm arm = offset_arm(chain(6));
  auto predicted = random_posture(arm, rng, 25.0);
  for (auto& P : predicted) P.translation() += 0.003 * Eigen::Vector3d::Random();  // a prediction with gaps
  std::vector<Pose> T(6, Pose::Identity());
  fill_topology(arm, std::vector<bool>(6, false), predicted, T);
  EXPECT_LT(mount_gap(arm, T), 1e-12);
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-12);
  for (int i = 0; i < 6; ++i) EXPECT_LT(rotation_angle(T[i], predicted[i]), 1e-9) << i;
}

TEST(Topology, TreeWithAKnownBranchTipAndAFreeBranch) {
  // 0 -> 1 -> {2 -> 3 -> 4, 5 -> 6}: 1, 2, 3, 5, 6 unknown, 0 and 4 known.
  std::mt19937 rng(test::test_seed() + 6);
  Arm arm = offset_arm({-1, 0, 1, 2, 3, 1, 5});
  auto truth = random_posture(arm, rng, 20.0);
  auto predicted = random_posture(arm, rng, 20.0);
  std::vector<bool> known = {true, false, false, false, true, false, false};
  auto T = truth;
  for (int i = 0; i < 7; ++i)
    if (!known[i]) T[i] = predicted[i];
  fill_topology(arm, known, predicted, T);
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-4);
  for (double b : joint_bends_deg(arm, T)) EXPECT_LE(b, 30.0 + 1e-3);
  EXPECT_TRUE(T[4].isApprox(truth[4], 0.0));
  // The free branch keeps its predicted bend relative to its parent.
  const Eigen::Vector3d rel_pred = predicted[1].linear().transpose() * axis_w(arm, predicted, 5);
  const Eigen::Vector3d rel_new = T[1].linear().transpose() * axis_w(arm, T, 5);
  EXPECT_LT(axis_angle_deg(rel_pred, rel_new), 1e-6);
}

TEST(Topology, JointLimitsHoldWhenTheTargetAsksForMore) {
  // Known links placed with bends of ~28 degrees on an arm that allows 10:
  // the filled links stay within 10 degrees of their parents (the gap cannot close).
  std::mt19937 rng(test::test_seed() + 7);
  Arm wide = offset_arm(chain(6), 30.0), tight = offset_arm(chain(6), 10.0);
  auto truth = random_posture(wide, rng, 28.0);
  std::vector<bool> known = {true, true, false, false, true, true};
  auto T = truth;
  fill_topology(tight, known, truth, T);
  auto bends = joint_bends_deg(tight, T);
  EXPECT_LE(bends[1], 10.0 + 1e-6);
  EXPECT_LE(bends[2], 10.0 + 1e-6);
}

TEST(Topology, EnforceJointLimitsTurnsLinksAboutTheirProximalPoints) {
  std::mt19937 rng(test::test_seed() + 8);
  Arm wide = offset_arm(chain(6), 30.0), tight = offset_arm(chain(6), 12.0);
  auto T = random_posture(wide, rng, 28.0);
  const auto gaps = joint_gaps(tight, T);
  EXPECT_GT(enforce_joint_limits(tight, T), 0);
  for (double b : joint_bends_deg(tight, T)) EXPECT_LE(b, 12.0 + 1e-9);
  const auto after = joint_gaps(tight, T);
  for (size_t j = 0; j < gaps.size(); ++j) EXPECT_NEAR(after[j], gaps[j], 1e-12) << "joint " << j;
  EXPECT_LT(mount_gap(tight, T), 1e-12);
  EXPECT_EQ(enforce_joint_limits(tight, T), 0);  // nothing left to turn
}

TEST(Topology, SampleGroundTruthMiddleLinkAndRun) {
  const std::string dir = test::shared_dir();
  if (dir.empty()) GTEST_SKIP() << "no shared folder";
  Sequence seq = Sequence::open(dir + "/data/sample-snake8");
  ASSERT_TRUE(seq.has_ground_truth());
  const Arm& arm = seq.arm();
  auto at = [&](int frame) {
    std::vector<Pose> T;
    for (int i = 0; i < arm.num_links(); ++i) T.push_back(seq.ground_truth()[i][frame]);
    return T;
  };
  const int frame = 30;
  auto truth = at(frame), predicted = at(frame - 5);
  ASSERT_LT(max_of(joint_gaps(arm, truth)), 1e-4) << "the sample's ground truth should be connected";
  // One middle link.
  std::vector<bool> known(arm.num_links(), true);
  known[3] = false;
  auto T = truth;
  T[3] = predicted[3];
  fill_topology(arm, known, predicted, T);
  EXPECT_LT(translation_distance(T[3], truth[3]), 0.002);
  EXPECT_LT(axis_angle_deg(axis_w(arm, T, 3), axis_w(arm, truth, 3)), 2.0);
  // A run of three.
  known.assign(arm.num_links(), true);
  known[2] = known[3] = known[4] = false;
  T = truth;
  for (int i = 2; i <= 4; ++i) T[i] = predicted[i];
  fill_topology(arm, known, predicted, T);
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-4);
  auto bends = joint_bends_deg(arm, T);
  for (size_t j = 0; j < bends.size(); ++j) EXPECT_LE(bends[j], arm.joints()[j].max_bend_deg + 1e-3);
  for (int i = 2; i <= 4; ++i) {
    EXPECT_LT(translation_distance(T[i], truth[i]), 0.01) << i;
    EXPECT_LT(axis_angle_deg(axis_w(arm, T, i), axis_w(arm, truth, i)), 10.0) << i;
  }
  // All but the tip unknown: one run of seven from the mount.
  std::vector<bool> tip_only(arm.num_links(), false);
  tip_only.back() = true;
  T = truth;
  fill_topology(arm, tip_only, predicted, T);
  EXPECT_LT(max_of(joint_gaps(arm, T)), 1e-4);
  EXPECT_LT(mount_gap(arm, T), 1e-12);
  // Time: the run of three, and the run of seven.
  const auto t0 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < 200; ++rep) {
    auto U = truth;
    fill_topology(arm, known, predicted, U);
    fill_topology(arm, tip_only, predicted, U);
  }
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 400;
  std::printf("[ timing   ] fill_topology on the sample: %.1f us per call\n", us);
}

TEST(Topology, WrongSizesNameTheArgument) {
  Arm arm = offset_arm(chain(3));
  std::vector<Pose> T(3, Pose::Identity()), P(3, Pose::Identity());
  EXPECT_THROW_MSG(fill_topology(arm, std::vector<bool>(2, false), P, T), FormatError, "known");
  EXPECT_THROW_MSG(fill_topology(arm, std::vector<bool>(3, false), std::vector<Pose>(4), T), FormatError, "predicted");
  std::vector<Pose> short_T(1, Pose::Identity());
  EXPECT_THROW_MSG(fill_topology(arm, std::vector<bool>(3, false), P, short_T), FormatError, "T_world_link");
  EXPECT_THROW_MSG(joint_gaps(arm, short_T), FormatError, "T_world_link");
}

}  // namespace
}  // namespace linktrack
