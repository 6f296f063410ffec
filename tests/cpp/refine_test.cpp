// Cooperative refinement: the analytic gradient against finite differences,
// closing the joints of a perturbed chain while the seen links stay on
// their edges, joint limits, untracked links, misuse, and the time for 8 links.
#include "linktrack/refine.h"

#include <chrono>
#include <cstdio>
#include <random>

#include <opencv2/imgproc.hpp>

#include "engine_fixtures.h"
#include "linktrack/contours.h"
#include "linktrack/error.h"
#include "linktrack/topology.h"
#include "test_util.h"

namespace linktrack {
namespace {

constexpr double kDeg = M_PI / 180.0;

// An 8-link chain of octagonal prisms (creases on every side) hanging in
// front of a camera, its true posture, and the distance image of its true
// contours (the edges a perfect detector would find).
struct Scene {
  Arm arm;
  Camera cam = test::test_camera(640, 480, 600.0);
  Pose T_world_cam = Pose::Identity();
  std::vector<Pose> truth;
  cv::Mat distance;
  std::vector<ContourTable> tables;

  // Contour samples of each link's template at the poses `at` (what the tracker hands over).
  std::vector<std::vector<ContourSample>> templates(const std::vector<Pose>& at) const {
    std::vector<std::vector<ContourSample>> out;
    for (int i = 0; i < arm.num_links(); ++i)
      out.push_back(make_template(tables[i], T_world_cam.inverse() * at[i], cam, ContourParams{}));
    return out;
  }
  std::vector<RefineLinkInput> inputs(const std::vector<Pose>& at, std::vector<bool> tracked = {}) const {
    auto t = templates(at);
    std::vector<RefineLinkInput> in(arm.num_links());
    for (int i = 0; i < arm.num_links(); ++i) {
      in[i].tracked = tracked.empty() || tracked[i];
      for (const auto& s : t[i]) in[i].model_points.push_back(s.model);
    }
    return in;
  }
};

// Bends of bend_min..bend_max degrees in random directions, the base pointing down the image.
std::vector<Pose> hanging_posture(const Arm& arm, std::mt19937& rng, double bend_min, double bend_max) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), v(0.0, 1.0);
  std::vector<Pose> T(arm.num_links(), Pose::Identity());
  for (int i : arm.order()) {
    const Link& l = arm.links()[i];
    const int p = arm.parent_link(i);
    Eigen::Matrix3d R;
    Eigen::Vector3d at;
    if (p < 0) {
      R = rotation_between(Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.2 * u(rng), 1, 0.2 * u(rng)).normalized()) *
          Eigen::AngleAxisd(M_PI * u(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      at = arm.base_world();
    } else {
      const double phi = M_PI * u(rng), bend = (bend_min + (bend_max - bend_min) * v(rng)) * kDeg;
      R = T[p].linear() * Eigen::AngleAxisd(bend, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0)).toRotationMatrix();
      at = T[p] * arm.links()[p].distal;
    }
    T[i].linear() = R;
    T[i].translation() = at - R * l.proximal;
  }
  return T;
}

Scene make_scene(std::mt19937& rng, double max_bend_deg = 30.0, double bend_min = 5.0, double bend_max = 18.0) {
  Scene s;
  s.arm = test::cylinder_chain(8, 0.05f, max_bend_deg);
  for (const Link& l : s.arm.links()) s.tables.push_back(pack_contour_table(*l.mesh, ContourParams{}.crease_deg));
  s.T_world_cam.translation() = Eigen::Vector3d(0.0, 0.2, -0.75);
  s.truth = hanging_posture(s.arm, rng, bend_min, bend_max);
  // Edges: the true contours, drawn as polylines through consecutive samples.
  cv::Mat edges(s.cam.height(), s.cam.width(), CV_8U, cv::Scalar(255));
  for (const auto& t : s.templates(s.truth)) {
    for (size_t k = 0; k < t.size(); ++k) {
      const cv::Point2f a(t[k].px.x(), t[k].px.y());
      cv::line(edges, a, a, cv::Scalar(0));
      if (k + 1 < t.size() && (t[k + 1].px - t[k].px).norm() < 8.f)
        cv::line(edges, a, cv::Point2f(t[k + 1].px.x(), t[k + 1].px.y()), cv::Scalar(0));
    }
  }
  cv::distanceTransform(edges, s.distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::min(s.distance, 50.0, s.distance);
  return s;
}

double max_of(const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); }
double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / v.size();
}

TEST(Refine, GradientMatchesFiniteDifferences) {
  // Central differences with h = 1e-6 units (1 nm): the energy is smooth
  // except where the bilinear interpolant crosses a pixel border, which a
  // step this small rarely straddles. Tolerance: 1e-4 of the gradient's
  // largest coordinate, per coordinate.
  std::mt19937 rng(test::test_seed() + 20);
  Scene s = make_scene(rng);
  std::vector<Pose> est = s.truth;
  for (auto& T : est) T = test::perturb(rng, T, 2.0, 2.0);
  std::vector<bool> tracked(8, true);
  tracked[3] = false;
  RefineProblem problem(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(est, tracked), est, RefineParams{});
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd x(problem.dimension());
    for (int k = 0; k < x.size(); ++k) x[k] = trial == 0 ? 0.0 : u(rng);
    Eigen::VectorXd g;
    problem.energy(x, &g);
    const double h = 1e-6, scale = g.cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0);
    int bad = 0;
    for (int k = 0; k < x.size(); ++k) {
      Eigen::VectorXd a = x, b = x;
      a[k] += h, b[k] -= h;
      const double fd = (problem.energy(a) - problem.energy(b)) / (2 * h);
      if (std::abs(fd - g[k]) > 1e-4 * scale) {
        ++bad;
        ADD_FAILURE() << "trial " << trial << " coordinate " << k << ": analytic " << g[k] << ", finite "
                      << "differences " << fd;
      }
    }
    EXPECT_EQ(bad, 0);
    // increments() inverts poses().
    const Eigen::VectorXd back = problem.increments(problem.poses(x));
    EXPECT_LT((back - x).cwiseAbs().maxCoeff(), 1e-9);
    // The constraint Jacobian the same way.
    Eigen::MatrixXd J;
    Eigen::VectorXd c = problem.constraints(x, &J);
    ASSERT_EQ(c.size(), 7);
    for (int k = 0; k < x.size(); ++k) {
      Eigen::VectorXd a = x, b = x;
      a[k] += h, b[k] -= h;
      const Eigen::VectorXd fd = (problem.constraints(a) - problem.constraints(b)) / (2 * h);
      EXPECT_LT((fd - J.col(k)).cwiseAbs().maxCoeff(), 1e-7) << "constraint column " << k;
    }
  }
}

TEST(Refine, ClosesTheJointsAndKeepsSeenLinksOnTheirEdges) {
  std::mt19937 rng(test::test_seed() + 21);
  for (int trial = 0; trial < 3; ++trial) {
    Scene s = make_scene(rng);
    std::vector<Pose> est = s.truth;
    for (auto& T : est) T = test::perturb(rng, T, 3.0, 3.0);
    auto in = s.inputs(est);
    std::vector<Pose> T = est;
    RefineParams p;
    p.time_budget_ms = 0;  // no time limit: accuracy here (200 evaluations), the time is measured below
    RefineResult r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, in, T, p);
    EXPECT_FALSE(r.kept_estimate) << r.stop;
    EXPECT_LT(r.cost_after, r.cost_before);
    EXPECT_LT(max_of(r.gaps_after), 1e-3) << "trial " << trial << " (before: " << max_of(r.gaps_before) << ")";
    EXPECT_LT(max_of(r.gaps_after), max_of(r.gaps_before));
    EXPECT_LT(mean_of(r.image_after), mean_of(r.image_before));
    double err_before = 0, err_after = 0;
    for (int i = 0; i < 8; ++i) {
      err_before += translation_distance(est[i], s.truth[i]);
      err_after += translation_distance(T[i], s.truth[i]);
    }
    EXPECT_LT(err_after, 0.6 * err_before) << "trial " << trial;
    std::printf("[ refine   ] trial %d: max gap %.2f -> %.2f mm, mean chamfer %.2f -> %.2f px, mean position error "
                "%.2f -> %.2f mm, %d evaluations, %.2f ms (%s)\n",
                trial, 1e3 * max_of(r.gaps_before), 1e3 * max_of(r.gaps_after), mean_of(r.image_before),
                mean_of(r.image_after), 1e3 * err_before / 8, 1e3 * err_after / 8, r.evaluations, r.ms,
                r.stop.c_str());
  }
}

TEST(Refine, JointLimitsHoldWhenTheEstimateViolatesThem) {
  // The truth bends 22-26 degrees at every joint; the arm allows 20.
  std::mt19937 rng(test::test_seed() + 22);
  Scene s = make_scene(rng, 20.0, 22.0, 26.0);
  ASSERT_GT(max_of(joint_bends_deg(s.arm, s.truth)), 21.0);
  std::vector<Pose> T = s.truth;
  RefineParams p;
  p.time_budget_ms = 0;  // deterministic: 200 evaluations
  RefineResult r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(s.truth), T, p);
  EXPECT_FALSE(r.kept_estimate) << r.stop;
  EXPECT_LT(r.max_bend_excess_deg, 1e-4);
  for (double b : joint_bends_deg(s.arm, T)) EXPECT_LE(b, 20.0 + 1e-4);
  // Without the limits, nothing moves a consistent truth.
  T = s.truth;
  p.joint_limits = false;
  r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(s.truth), T, p);
  EXPECT_GT(r.max_bend_excess_deg, 1.0);
}

TEST(Refine, SkipConsistentLeavesAClosedChainAndRefinesAnOpenOne) {
  std::mt19937 rng(test::test_seed() + 25);
  Scene s = make_scene(rng);
  RefineParams p;
  p.skip_consistent = true;
  // The truth, a little off its edges but closed and within its limits: kept as it is.
  std::vector<Pose> closed = s.truth;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (auto& T : closed) T = rotation_about(R, s.arm.base_world()) * T;  // the whole arm turned about the mount
  ASSERT_LT(max_of(joint_gaps(s.arm, closed)), 1e-9);
  std::vector<Pose> T = closed;
  RefineResult r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(closed), T, p);
  EXPECT_EQ(r.stop, "consistent");
  EXPECT_EQ(r.evaluations, 0);
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(T[i].isApprox(closed[i], 1e-12)) << i;
  // Without the skip the image term moves it.
  T = closed;
  p.skip_consistent = false;
  r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(closed), T, p);
  EXPECT_GT(r.evaluations, 0);
  EXPECT_FALSE(r.kept_estimate) << r.stop;
  // Open joints are refined with the skip on.
  std::vector<Pose> open = s.truth;
  for (auto& P : open) P = test::perturb(rng, P, 3.0, 3.0);
  T = open;
  p.skip_consistent = true;
  r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(open), T, p);
  EXPECT_GT(r.evaluations, 0);
  EXPECT_LT(max_of(r.gaps_after), max_of(r.gaps_before));
}

TEST(Refine, UntrackedLinkMovesOnlyByTheChain) {
  std::mt19937 rng(test::test_seed() + 23);
  Scene s = make_scene(rng);
  std::vector<bool> tracked(8, true);
  tracked[4] = false;
  std::vector<Pose> est = s.truth;
  est[4].translation() += Eigen::Vector3d(0.003, -0.002, 0.002);  // a 4 mm error of the untracked link
  std::vector<Pose> T = est;
  RefineParams p;
  p.time_budget_ms = 0;  // deterministic: 200 evaluations
  RefineResult r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(est, tracked), T, p);
  EXPECT_LT(translation_distance(T[4], s.truth[4]), 5e-4);
  for (int i : {0, 1, 2, 6, 7}) EXPECT_LT(translation_distance(T[i], s.truth[i]), 5e-4) << i;
  EXPECT_LT(max_of(r.gaps_after), 5e-4);
  // With no chain term (alpha = 0) the untracked link has no reason to move at all.
  T = est;
  p.alpha = 0;
  refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, s.inputs(est, tracked), T, p);
  EXPECT_LT(translation_distance(T[4], est[4]), 1e-6);
  EXPECT_LT(rotation_angle(T[4], est[4]), 1e-6);
}

TEST(Refine, TimeForEightLinksOf150Points) {
  std::mt19937 rng(test::test_seed() + 24);
  Scene s = make_scene(rng);
  std::vector<Pose> est = s.truth;
  for (auto& T : est) T = test::perturb(rng, T, 2.0, 2.0);
  auto in = s.inputs(est);
  for (auto& l : in) {  // exactly 150 points per link: repeat or drop samples
    std::vector<Eigen::Vector3f> pts;
    for (int k = 0; k < 150; ++k) pts.push_back(l.model_points[k % l.model_points.size()]);
    l.model_points = pts;
  }
  std::vector<double> ms, gaps;
  int evals = 0;
  double gap_before = 0;
  for (int rep = 0; rep < 10; ++rep) {
    std::vector<Pose> T = est;
    RefineResult r = refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, in, T);  // default budget
    ms.push_back(r.ms), gaps.push_back(max_of(r.gaps_after));
    evals += r.evaluations;
    gap_before = max_of(r.gaps_before);
  }
  std::sort(ms.begin(), ms.end());
  std::vector<double> sorted_gaps = gaps;
  std::sort(sorted_gaps.begin(), sorted_gaps.end());
  const double median_gap = sorted_gaps[5];
  {
    RefineProblem problem(s.arm, s.cam, s.T_world_cam, s.distance, in, est, RefineParams{});
    Eigen::VectorXd x = Eigen::VectorXd::Constant(problem.dimension(), 0.1), g;
    const auto t0 = std::chrono::steady_clock::now();
    double sink = 0;
    for (int k = 0; k < 1000; ++k) sink += problem.energy(x, &g);
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 1000;
    std::printf("[ timing   ] energy+gradient: %.1f us per evaluation (%g)\n", us, sink * 0);
  }
  std::printf("[ timing   ] refine_arm 8 links x 150 points: median %.2f ms (min %.2f, max %.2f), %.0f evaluations "
              "on average, max gap %.2f -> %.3f mm (median of the runs)\n",
              ms[5], ms[0], ms[9], evals / 10.0, 1e3 * gap_before, 1e3 * median_gap);
  // Speed is the benchmarks' business (linktrack bench track), not a test's:
  // the machines are shared. The budget is evaluations, so progress is not.
  EXPECT_LT(median_gap, 0.5 * gap_before);
}

TEST(Refine, MisuseIsAFormatError) {
  std::mt19937 rng(test::test_seed() + 25);
  Scene s = make_scene(rng);
  std::vector<Pose> T = s.truth;
  auto in = s.inputs(T);
  std::vector<RefineLinkInput> short_in(3);
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, short_in, T), FormatError, "links");
  std::vector<Pose> short_T(2, Pose::Identity());
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, in, short_T), FormatError, "T_world_link");
  cv::Mat small(100, 100, CV_32F, cv::Scalar(1));
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, small, in, T), FormatError, "distance");
  cv::Mat bytes(480, 640, CV_8U, cv::Scalar(1));
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, bytes, in, T), FormatError, "float32");
  Camera distorted(s.cam.K(), {0.1, 0, 0, 0, 0}, 640, 480);
  EXPECT_THROW_MSG(refine_arm(s.arm, distorted, s.T_world_cam, s.distance, in, T), FormatError, "distortion");
  RefineParams p;
  p.inlier_px = 0;
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, in, T, p), FormatError, "inlier_px");
  p = RefineParams{};
  p.consistent_gap_m = -1;
  EXPECT_THROW_MSG(refine_arm(s.arm, s.cam, s.T_world_cam, s.distance, in, T, p), FormatError, "consistent_gap_m");
  // No tracked link: no distance image needed.
  std::vector<RefineLinkInput> none(8);
  EXPECT_NO_THROW(refine_arm(s.arm, s.cam, s.T_world_cam, cv::Mat(), none, T));
}

}  // namespace
}  // namespace linktrack
