// The template engine: the sampling rule, hand-made cases with known answers,
// and the device kernel held to the C++ reference on fresh random scenes.
#include "linktrack/template_engine.h"

#include <algorithm>
#include <random>

#include <opencv2/imgproc.hpp>

#include "engine_fixtures.h"
#include "linktrack/contour_bounds.h"
#include "linktrack/error.h"
#include "linktrack/viewpoints.h"
#include "test_util.h"

namespace linktrack {
namespace {

// A polyline facing the camera at z = 1 as a mesh-free contour table: every
// segment a crease (a contour when its face is front-facing); consecutive
// segments share a vertex when `connected`.
ContourTable polyline(const std::vector<Eigen::Vector2f>& pts_m, bool connected) {
  ContourTable t;
  uint32_t nv = 0;
  for (size_t i = 0; i + 1 < pts_m.size(); ++i) {
    PackedSegment s{};
    s.p0[0] = pts_m[i].x(), s.p0[1] = pts_m[i].y(), s.p0[2] = 1.f;
    s.p1[0] = pts_m[i + 1].x(), s.p1[1] = pts_m[i + 1].y(), s.p1[2] = 1.f;
    s.n0[2] = s.n1[2] = -1.f;  // facing the camera at the origin
    s.d0 = s.d1 = -1.f;
    s.v0 = connected ? static_cast<uint32_t>(i) : nv++;
    s.v1 = (connected ? static_cast<uint32_t>(i + 1) : nv++) | kSegmentCrease;
    t.segments.push_back(s);
  }
  if (connected) nv = static_cast<uint32_t>(pts_m.size());
  t.vertex_offsets.assign(nv + 1, 0);
  std::vector<std::vector<uint32_t>> at(nv);
  for (uint32_t i = 0; i < t.segments.size(); ++i) {
    at[t.segments[i].v0].push_back(i);
    at[t.segments[i].v1 & kVertexMask].push_back(i);
  }
  for (uint32_t v = 0; v < nv; ++v) {
    t.vertex_offsets[v + 1] = t.vertex_offsets[v] + static_cast<uint32_t>(at[v].size());
    t.vertex_segments.insert(t.vertex_segments.end(), at[v].begin(), at[v].end());
  }
  return t;
}

std::vector<ContourSample> sample(const ContourTable& t, float spacing) {
  Camera cam = test::test_camera(640, 480, 100.0);  // 1 cm at z = 1 is 1 px
  ContourParams p;
  p.spacing_px = spacing;
  return make_template(t, Pose::Identity(), cam, p);
}

TEST(Sampling, LongSegmentGetsEqualSteps) {
  // 0 .. 10 px along x: spacing 3 -> floor(10/3) = 3 samples at 1/6, 3/6, 5/6 of the length.
  auto s = sample(polyline({{0.f, 0.f}, {0.10f, 0.f}}, true), 3.f);
  ASSERT_EQ(s.size(), 3u);
  const float cx = 319.5f;
  EXPECT_NEAR(s[0].px.x(), cx + 10.f / 6, 1e-3);
  EXPECT_NEAR(s[1].px.x(), cx + 5.f, 1e-3);
  EXPECT_NEAR(s[2].px.x(), cx + 50.f / 6, 1e-3);
  EXPECT_NEAR(s[1].model.x(), 0.05f, 1e-6);
  EXPECT_NEAR(s[1].depth, 1.f, 1e-6);
  EXPECT_NEAR(s[0].dir.x(), 1.f, 1e-6);
}

TEST(Sampling, ShortSegmentsAreJoinedUntilLongerThanSpacing) {
  // Ten connected segments of 1.2 px with spacing 3: runs of 3 segments
  // (3.6 px > 3) give a sample at their midpoints; the last segment (1.2 px)
  // is below half the spacing and is dropped.
  std::vector<Eigen::Vector2f> pts;
  for (int i = 0; i <= 10; ++i) pts.push_back({0.012f * i, 0.f});
  auto s = sample(polyline(pts, true), 3.f);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_NEAR(s[0].px.x() - 319.5f, 1.8f, 1e-3);   // midpoint of 0 .. 3.6
  EXPECT_NEAR(s[1].px.x() - 319.5f, 5.4f, 1e-3);   // of 3.6 .. 7.2
  EXPECT_NEAR(s[2].px.x() - 319.5f, 9.0f, 1e-3);   // of 7.2 .. 10.8
  // The same segments not connected: each alone is 1.2 px < 1.5, none is sampled.
  EXPECT_TRUE(sample(polyline(pts, false), 3.f).empty());
  // A run cut short but at least half the spacing keeps its midpoint: 2 segments = 2.4 px.
  auto two = sample(polyline({{0.f, 0.f}, {0.012f, 0.f}, {0.024f, 0.f}}, true), 3.f);
  ASSERT_EQ(two.size(), 1u);
  EXPECT_NEAR(two[0].px.x() - 319.5f, 1.2f, 1e-3);
}

TEST(Sampling, ChainsFollowTheContourNotTheTableOrder) {
  // The same 10 short segments in shuffled table order: the walk still joins
  // them along the polyline (from the lowest-index one onwards, then the rest).
  std::vector<Eigen::Vector2f> pts;
  for (int i = 0; i <= 10; ++i) pts.push_back({0.012f * i, 0.f});
  ContourTable t = polyline(pts, true);
  std::vector<PackedSegment> shuffled = {t.segments[5], t.segments[0], t.segments[9], t.segments[1],
                                         t.segments[8], t.segments[2], t.segments[7], t.segments[3],
                                         t.segments[6], t.segments[4]};
  t.segments = shuffled;
  std::vector<std::vector<uint32_t>> at(pts.size());
  for (uint32_t i = 0; i < t.segments.size(); ++i) {
    at[t.segments[i].v0].push_back(i);
    at[t.segments[i].v1 & kVertexMask].push_back(i);
  }
  t.vertex_segments.clear();
  for (size_t v = 0; v < pts.size(); ++v) {
    t.vertex_offsets[v + 1] = t.vertex_offsets[v] + static_cast<uint32_t>(at[v].size());
    t.vertex_segments.insert(t.vertex_segments.end(), at[v].begin(), at[v].end());
  }
  // Chain from table segment 0 (old 5: x = 6 .. 12 px, 5 segments: a run of
  // 3.6 px, then a 2.4 px remainder >= 1.5 keeps its midpoint), then from
  // old 0 (x = 0 .. 6 px, stopping where old 5 is already used).
  auto s = sample(t, 3.f);
  ASSERT_EQ(s.size(), 4u);
  const float expect[4] = {7.8f, 10.8f, 1.8f, 4.8f};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(s[i].px.x() - 319.5f, expect[i], 1e-3) << i;
}

TEST(Sampling, CubeFaceOnHasFourSilhouetteEdgesOnly) {
  Mesh cube = Mesh::from_triangles(test::cube_corners(0.1f, Eigen::Vector3f(-0.05f, -0.05f, -0.05f)), "cube");
  Camera cam = test::test_camera(640, 480, 500.0);
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0, 0, 0.5);  // front face at z = 0.45, 111 px wide
  ContourParams p;
  p.spacing_px = 2.0;
  auto segs = pack_contour_table(cube, p.crease_deg);
  auto s = make_template(segs, T, cam, p);
  const float half = 500.f * 0.05f / 0.45f;
  for (const auto& q : s) {
    const float dx = std::abs(q.px.x() - 319.5f), dy = std::abs(q.px.y() - 239.5f);
    // On the square outline of the front face, nowhere else (no back or side creases, no diagonal).
    EXPECT_NEAR(std::max(dx, dy), half, 1e-3) << q.px.transpose();
    EXPECT_NEAR(q.model.z(), -0.05f, 1e-6);
  }
  // Four edges of 2*half px, floor(2*half/2) samples each.
  EXPECT_EQ(static_cast<int>(s.size()), 4 * static_cast<int>(std::floor(2 * half / 2.f)));
}

class EngineBoth : public ::testing::Test {
 protected:
  static std::string device() { return ""; }
};

TEST(Engine, OwnSamplesScoreZeroAndShiftedScoreAboutThree) {
  std::mt19937 rng(test::test_seed());
  std::vector<Link> links(1);
  links[0].name = "ball";
  links[0].mesh = std::make_shared<const Mesh>(test::uv_sphere(0.04f, 24, 48));
  links[0].proximal = {0, 0, -0.04};
  links[0].distal = {0, 0, 0.04};
  Arm arm = Arm::from_parts("one", links, {}, 0, Eigen::Vector3d::Zero(), "test");
  Camera cam = test::test_camera();
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0.01, -0.02, 0.4);
  for (const std::string dev : {"cpu", ""}) {
    SCOPED_TRACE(dev.empty() ? "vulkan" : dev);
    EngineParams params;
    TemplateEngine engine(arm, cam, params, dev);
    auto tmpl = engine.make_template(0, T);
    ASSERT_GT(tmpl.size(), 80u);  // a 100 px circle at 3 px spacing
    std::vector<Eigen::Vector2f> own, shifted;
    for (const auto& q : tmpl) {
      own.push_back(q.px);
      // 3 px along the outward normal of the outline.
      Eigen::Vector2f n(-q.dir.y(), q.dir.x());
      if (n.dot(q.px - Eigen::Vector2f(cam.cx(), cam.cy())) < 0) n = -n;
      shifted.push_back(q.px + 3.f * n);
    }
    cv::Mat d0 = test::distance_of_points(own, cam.width(), cam.height(), rng, 0);
    auto r = engine.score(d0, {{T}});
    EXPECT_EQ(r.samples[0], static_cast<int>(tmpl.size()));
    EXPECT_EQ(r.inliers[0], r.samples[0]);
    EXPECT_FLOAT_EQ(r.mean_distance[0], 0.f);
    EXPECT_EQ(r.best[0], 0);
    cv::Mat d3 = test::distance_of_points(shifted, cam.width(), cam.height(), rng, 0);
    r = engine.score(d3, {{T}});
    EXPECT_NEAR(r.mean_distance[0], 3.f, 0.35f);
    EXPECT_EQ(r.inliers[0], r.samples[0]);

    // Oriented: edges running along the outline keep every sample an inlier;
    // edges across it (turned 90 degrees) keep none.
    cv::Mat along(cam.height(), cam.width(), CV_32FC2, cv::Scalar(0.f, 0.f)), across = along.clone();
    for (const auto& q : tmpl) {
      const int x = static_cast<int>(std::floor(q.px.x() + 0.5f)), y = static_cast<int>(std::floor(q.px.y() + 0.5f));
      along.at<cv::Vec2f>(y, x) = cv::Vec2f(q.dir.x(), q.dir.y());
      across.at<cv::Vec2f>(y, x) = cv::Vec2f(-q.dir.y(), q.dir.x());
    }
    r = engine.score(d0, {{T}}, nullptr, &along);
    EXPECT_EQ(r.inliers[0], r.samples[0]);
    r = engine.score(d0, {{T}}, nullptr, &across);
    EXPECT_EQ(r.inliers[0], 0);
    EXPECT_FLOAT_EQ(r.score[0], static_cast<float>(params.inlier_px));
  }
}

TEST(Engine, AMovedEngineScoresAsBefore) {
  // The backends share the engine's tables: moving the engine must not leave them behind.
  std::mt19937 rng(test::test_seed() + 4);
  Arm arm = test::random_arm(rng, 2);
  Camera cam = test::test_camera();
  std::vector<std::vector<Pose>> hyps{{test::random_pose_in_view(rng)}, {test::random_pose_in_view(rng)}};
  cv::Mat dist(cam.height(), cam.width(), CV_32F, cv::Scalar(2.f));
  for (const std::string dev : {"cpu", ""}) {
    SCOPED_TRACE(dev.empty() ? "vulkan" : dev);
    TemplateEngine a(arm, cam, {}, dev);
    const ScoreResult before = a.score(dist, hyps);
    TemplateEngine b(std::move(a));
    TemplateEngine c(arm, cam, {}, dev);
    c = std::move(b);
    const ScoreResult after = c.score(dist, hyps);
    EXPECT_EQ(after.samples, before.samples);
    EXPECT_EQ(after.inliers, before.inliers);
  }
}

// A call naming the images of the one before (images_id) scores them
// without copying them again: on the device a changed image under the same
// id is not seen (that is the promise the caller makes), a new id is, and an
// image the first call did not pass is copied by the second.
TEST(Engine, ImagesNamedByTheSameIdAreCopiedOnce) {
  std::mt19937 rng(test::test_seed() + 5);
  Arm arm = test::random_arm(rng, 2);
  Camera cam = test::test_camera();
  TemplateEngine cpu(arm, cam, {}, "cpu"), dev(arm, cam, {}, "");
  std::vector<std::vector<Pose>> hyps(2);
  for (auto& h : hyps) {
    const Pose c = test::random_pose_in_view(rng);
    for (int k = 0; k < 20; ++k) h.push_back(test::perturb(rng, c, 3.0, 3.0));
  }
  cv::Mat d1(cam.height(), cam.width(), CV_32F), d2;
  cv::randu(d1, 0.f, 12.f);
  d2 = 12.f - d1;
  cv::Mat dir(cam.height(), cam.width(), CV_32FC2, cv::Scalar(1.f, 0.f));
  const ScoreResult want1 = cpu.score(d1, hyps), want2 = cpu.score(d2, hyps), want2o = cpu.score(d2, hyps, nullptr, &dir);
  ASSERT_NE(want1.inliers, want2.inliers);
  ASSERT_NE(want2.inliers, want2o.inliers);
  EXPECT_EQ(dev.score(d1, hyps, nullptr, nullptr, 7).inliers, want1.inliers);
  EXPECT_EQ(dev.score(d2, hyps, nullptr, nullptr, 7).inliers, want1.inliers) << "id 7 again: d1 is kept";
  EXPECT_EQ(dev.score(d2, hyps, nullptr, nullptr, 8).inliers, want2.inliers) << "a new id: d2 is copied";
  EXPECT_EQ(dev.score(d2, hyps, nullptr, &dir, 8).inliers, want2o.inliers) << "the direction image is new to id 8";
  EXPECT_EQ(dev.score(d1, hyps).inliers, want1.inliers) << "id 0: always copied";
  EXPECT_EQ(dev.score(d2, hyps, nullptr, nullptr, 0).inliers, want2.inliers);
  EXPECT_EQ(cpu.score(d2, hyps, nullptr, nullptr, 0).inliers, want2.inliers);
}

// The device copies only the image rows the call's samples can reach, and
// under one images id only the rows beyond those it holds: a call whose
// templates reach other rows of the same images gets them copied, so it
// still scores what the reference does (stale rows from another image would
// show in the counts).
TEST(Engine, OnlyReachableRowsAreCopiedAndAreEnoughForTheReferencesScores) {
  std::mt19937 rng(test::test_seed() + 11);
  Arm arm = test::random_arm(rng, 1);
  Camera cam = test::test_camera();
  TemplateEngine cpu(arm, cam, {}, "cpu"), dev(arm, cam, {}, "");
  auto near_row = [&](double v) {  // hypotheses about a pose whose origin projects to row v
    Pose c = test::random_pose_in_view(rng);
    const double z = c.translation().z();
    c.translation().y() = (v - cam.cy()) * z / cam.fy();
    std::vector<std::vector<Pose>> h(1);
    for (int k = 0; k < 12; ++k) h[0].push_back(test::perturb(rng, c, 3.0, 2.0));
    return h;
  };
  const std::vector<std::vector<Pose>> top = near_row(110), bottom = near_row(370);
  std::vector<std::vector<Pose>> all = top;
  all[0].insert(all[0].end(), bottom[0].begin(), bottom[0].end());
  cv::Mat d1(cam.height(), cam.width(), CV_32F), d2;
  cv::randu(d1, 0.f, 12.f);
  d2 = 12.f - d1;
  cv::Mat dir(cam.height(), cam.width(), CV_32FC2, cv::Scalar(0.f, 1.f)), dir2(dir.size(), CV_32FC2, cv::Scalar(1.f, 0.f));
  const ScoreResult want_bottom = cpu.score(d1, bottom, nullptr, &dir);
  ASSERT_GT(want_bottom.total_samples(), 0);
  ASSERT_NE(cpu.score(d2, bottom, nullptr, &dir2).inliers, want_bottom.inliers);
  // Every reachable row of the device's buffers first holds the other image.
  const ScoreResult other = dev.score(d2, all, nullptr, &dir2, 21);
  EXPECT_EQ(other.inliers, cpu.score(d2, all, nullptr, &dir2).inliers);
  const ScoreResult t = dev.score(d1, top, nullptr, &dir, 22);
  EXPECT_EQ(t.inliers, cpu.score(d1, top, nullptr, &dir).inliers);
  EXPECT_GT(t.timings.upload_rows, 0);
  EXPECT_LT(t.timings.upload_rows, cam.height()) << "the top's templates cannot reach every row";
  const ScoreResult b = dev.score(d1, bottom, nullptr, &dir, 22);  // the same images: only the new rows
  EXPECT_EQ(b.samples, want_bottom.samples);
  EXPECT_EQ(b.inliers, want_bottom.inliers);
}

TEST(Engine, OutsideTheImageKeepsNoInliersAndAnEmptyListSkipsItsLink) {
  std::mt19937 rng(test::test_seed());
  Arm arm = test::random_arm(rng, 2);
  Camera cam = test::test_camera();
  cv::Mat zero(cam.height(), cam.width(), CV_32F, cv::Scalar(0.f));
  Pose left = Pose::Identity(), behind = Pose::Identity();
  left.translation() = Eigen::Vector3d(-2.0, 0, 0.5);   // far left of the image
  behind.translation() = Eigen::Vector3d(0, 0, -0.5);  // behind the camera
  for (const std::string dev : {"cpu", ""}) {
    TemplateEngine engine(arm, cam, {}, dev);
    auto r = engine.score(zero, {{left, behind}, {left}});
    EXPECT_EQ(r.samples[0], 0);
    EXPECT_EQ(r.inliers[0], 0);
    EXPECT_EQ(r.inliers[1], 0);
    EXPECT_EQ(r.best[0], -1);
    // A link without hypotheses is skipped; the others score as when it had some.
    Pose front = Pose::Identity();
    front.translation() = Eigen::Vector3d(0, 0, 0.4);
    const auto both = engine.score(zero, {{front, left}, {front}});
    const auto one = engine.score(zero, {{}, {front}});
    EXPECT_EQ(one.best[0], -1);
    EXPECT_EQ(one.samples[0], 0);
    EXPECT_GT(both.samples[both.num_hypotheses], 0);
    EXPECT_EQ(one.samples[one.num_hypotheses], both.samples[both.num_hypotheses]);
    EXPECT_EQ(one.inliers[one.num_hypotheses], both.inliers[both.num_hypotheses]);
    EXPECT_EQ(one.best[1], both.best[1]);
    EXPECT_EQ(engine.score(zero, {{}, {}}).best, std::vector<int>({-1, -1}));
    EXPECT_THROW_MSG(engine.score(zero, {{left}}), FormatError, "hypotheses for 1 links, the arm has 2");
    EXPECT_THROW_MSG(engine.score(cv::Mat(10, 10, CV_32F), {{left}, {left}}), FormatError, "distance image is 10x10");
  }
}

// Comparing a link at two poses by its whole-size score: samples outside the
// image count `outside`, and the weight, not the pose's own sample count,
// says how much the link weighs, so a link out of the image weighs the same
// whether it projects to few samples or to many.
TEST(Chamfer, WholeSizeScoreWeighsALinkByItsWeightNotItsSampleCount) {
  std::mt19937 rng(test::test_seed());
  Arm arm = test::random_arm(rng, 1);
  Camera cam = test::test_camera();
  cv::Mat two(cam.height(), cam.width(), CV_32F, cv::Scalar(2.f));
  TemplateEngine engine(arm, cam, {}, "cpu");
  Pose far_off = Pose::Identity(), near_off = Pose::Identity(), seen = Pose::Identity(), edge = Pose::Identity();
  far_off.translation() = Eigen::Vector3d(-2.0, 0, 1.0);   // left of the image, small
  near_off.translation() = Eigen::Vector3d(-1.0, 0, 0.3);  // left of the image, large
  seen.translation() = Eigen::Vector3d(0, 0, 0.5);
  const auto small = engine.make_template(0, far_off), large = engine.make_template(0, near_off);
  ASSERT_GT(large.size(), 2 * small.size());
  const double outside = 5.0, weight = 100.0;
  for (const auto* t : {&small, &large}) {
    const ChamferScore s = truncated_chamfer(*t, two, 8.0);
    EXPECT_EQ(s.count, 0);
    EXPECT_DOUBLE_EQ(whole_size_score(s, t->size(), outside, weight), outside * weight);
  }
  const auto in_view = engine.make_template(0, seen);
  const ChamferScore s = truncated_chamfer(in_view, two, 8.0);
  ASSERT_EQ(s.count, static_cast<int>(in_view.size()));
  EXPECT_DOUBLE_EQ(whole_size_score(s, in_view.size(), outside, weight), 2.0 * weight);
  // Part in view: the mean over the whole template, scaled to the weight.
  edge.translation() = Eigen::Vector3d(cam.cx() * 0.5 / cam.fx(), 0, 0.5);  // the centre on the right border
  const auto part = engine.make_template(0, edge);
  const ChamferScore p = truncated_chamfer(part, two, 8.0);
  ASSERT_GT(p.count, 0);
  ASSERT_LT(p.count, static_cast<int>(part.size()));
  const double in = p.count, n = static_cast<double>(part.size());
  EXPECT_NEAR(whole_size_score(p, part.size(), outside, weight), (2.0 * in + outside * (n - in)) / n * weight, 1e-9);
  EXPECT_DOUBLE_EQ(whole_size_score(p, 0, outside, weight), outside * weight);  // no template: all outside
}

// The device kernel against the C++ reference, on fresh random meshes,
// hypotheses and distance images. Budget: samples whose pixel or inlier
// decision sits on a rounding boundary may differ (float division and sqrt
// may round differently on the device); at most 0.1% of the samples and of
// the templates' counts, and mean distances of templates with equal counts
// within 1e-3 px.
TEST(EngineAgreement, DeviceMatchesReferenceOnRandomScenes) {
  const unsigned seed = test::test_seed();
  std::mt19937 rng(seed);
  for (int scene = 0; scene < 3; ++scene) {
    SCOPED_TRACE("scene " + std::to_string(scene) + ", LINKTRACK_TEST_SEED=" + std::to_string(seed));
    Arm arm = test::random_arm(rng, 4);
    Camera cam = test::test_camera(640, 480, 400.0 + 200.0 * scene);
    EngineParams params;
    params.contour.spacing_px = 2.0 + scene;
    params.min_inliers = 5;
    TemplateEngine cpu(arm, cam, params, "cpu"), dev(arm, cam, params, "");
    ASSERT_TRUE(dev.on_device());
    std::vector<std::vector<Pose>> hyps(arm.num_links());
    std::vector<Eigen::Vector2f> outline;
    for (int l = 0; l < arm.num_links(); ++l) {
      Pose centre = test::random_pose_in_view(rng);
      for (const auto& q : cpu.make_template(l, centre)) outline.push_back(q.px);
      const int n = 50 + 40 * l;  // links with different hypothesis counts
      // Spreads from a tight grid (most segments certain on the host) to a wide search (few).
      const double spread_deg = 1.0 + 6.0 * l;
      for (int h = 0; h < n; ++h) hyps[l].push_back(test::perturb(rng, centre, spread_deg, spread_deg));
    }
    cv::Mat dist = test::distance_of_points(outline, cam.width(), cam.height(), rng, 40);
    // Edge directions: a smooth random field of unit tangents.
    cv::Mat angle(cam.height() / 16, cam.width() / 16, CV_32F), dir(cam.height(), cam.width(), CV_32FC2);
    cv::randu(angle, 0.0, 2.0 * M_PI);
    cv::resize(angle, angle, dist.size(), 0, 0, cv::INTER_LINEAR);
    dir.forEach<cv::Vec2f>([&](cv::Vec2f& t, const int* p) {
      const float a = angle.at<float>(p[0], p[1]);
      t = cv::Vec2f(std::cos(a), std::sin(a));
    });
    // An occlusion image with two regions: link 0 in front of everything
    // over the box of link 1's first template (it hides link 1 there), and
    // link 1 behind everything over the rest of link 2's box (it hides nothing).
    OcclusionImage occ{cv::Mat(cam.height(), cam.width(), CV_32F, cv::Scalar(INFINITY)),
                       cv::Mat(cam.height(), cam.width(), CV_32S, cv::Scalar(-1))};
    const cv::Rect image_rect(0, 0, cam.width(), cam.height());
    auto box_of = [&](int l) {
      std::vector<cv::Point2f> px;
      for (const auto& q : cpu.make_template(l, hyps[l][0])) px.emplace_back(q.px.x(), q.px.y());
      return px.empty() ? cv::Rect() : cv::boundingRect(px) & image_rect;
    };
    occ.depth(box_of(2)).setTo(50.f);
    occ.label(box_of(2)).setTo(1);
    occ.depth(box_of(1)).setTo(0.05f);
    occ.label(box_of(1)).setTo(0);
    long long unoccluded_total = 0;
    for (const int mode : {0, 1, 2}) {
      const bool oriented = mode == 1, occluded = mode == 2;
      SCOPED_TRACE(oriented ? "oriented" : occluded ? "occluded" : "plain");
      const cv::Mat* d = oriented ? &dir : nullptr;
      const OcclusionImage* o = occluded ? &occ : nullptr;
      ScoreResult a = cpu.score(dist, hyps, o, d), b = dev.score(dist, hyps, o, d);
      long long total = 0, diff_samples = 0, diff_inliers = 0, compared = 0, inl = 0;
      int bad_mean = 0;
      for (int l = 0; l < arm.num_links(); ++l)
        for (size_t h = 0; h < hyps[l].size(); ++h) {
          const size_t k = l * static_cast<size_t>(a.num_hypotheses) + h;
          total += a.samples[k];
          inl += a.inliers[k];
          diff_samples += std::abs(a.samples[k] - b.samples[k]);
          diff_inliers += std::abs(a.inliers[k] - b.inliers[k]);
          if (a.samples[k] == b.samples[k] && a.inliers[k] == b.inliers[k]) {
            ++compared;
            if (std::abs(a.mean_distance[k] - b.mean_distance[k]) > 1e-3f) ++bad_mean;
          }
        }
      ASSERT_GT(total, 5000);
      if (oriented) EXPECT_GT(inl, total / 20) << "the orientation test should keep some inliers";
      if (mode == 0) unoccluded_total = total;
      if (occluded) {
        // A sample goes where the image shows another link nearer than it.
        long long kept = 0;
        for (int l = 0; l < arm.num_links(); ++l)
          for (size_t h = 0; h < hyps[l].size(); ++h)
            for (const auto& q : cpu.make_template(l, hyps[l][h])) {
              const int x = static_cast<int>(std::floor(q.px.x() + 0.5f)), y = static_cast<int>(std::floor(q.px.y() + 0.5f));
              if (x < 0 || y < 0 || x >= cam.width() || y >= cam.height()) continue;
              const int lab = occ.label.at<int>(y, x);
              kept += !(lab >= 0 && lab != l && occ.depth.at<float>(y, x) < q.depth - params.occlusion_margin_m);
            }
        EXPECT_EQ(total, kept) << "samples kept under the occlusion image";
        EXPECT_LT(total, unoccluded_total) << "the occlusion image should hide some samples";
      }
      EXPECT_LE(diff_samples, total / 1000) << "samples differ: " << diff_samples << " of " << total;
      EXPECT_LE(diff_inliers, total / 1000) << "inliers differ: " << diff_inliers << " of " << total;
      EXPECT_LE(bad_mean, compared / 1000) << "mean distances off by > 1e-3 px";
      int best_diff = 0;
      for (int l = 0; l < arm.num_links(); ++l) best_diff += a.best[l] != b.best[l];
      EXPECT_LE(best_diff, 1) << "best templates differ";
    }
  }
}

// The occlusion image is rendered at half resolution and enlarged: it must
// agree with the full-resolution render on all but the pixels along the
// outlines.
TEST(Engine, HalfResolutionOcclusionMatchesTheFullRender) {
  std::mt19937 rng(test::test_seed() + 2);
  Arm arm = test::random_arm(rng, 4);
  Camera cam = test::test_camera(639, 479, 500.0);  // odd sizes: the last row and column have half a pixel
  EngineParams full_params, half_params;
  full_params.occlusion_downsample = 1;
  half_params.occlusion_downsample = 2;
  TemplateEngine full(arm, cam, full_params, "cpu"), half(arm, cam, half_params, "cpu");
  std::vector<Pose> T(arm.num_links());
  for (Pose& p : T) p = test::random_pose_in_view(rng);
  const OcclusionImage a = full.render_occlusion(T), b = half.render_occlusion(T);
  ASSERT_EQ(b.label.size(), a.label.size());
  ASSERT_EQ(b.depth.type(), CV_32F);
  // Along outlines, and where a surface runs steeply away, a pixel reads its
  // neighbour's value: a few per cent of the arm's pixels.
  long long arm_px = 0, label_differs = 0, depth_differs = 0;
  for (int y = 0; y < cam.height(); ++y)
    for (int x = 0; x < cam.width(); ++x) {
      const int la = a.label.at<int>(y, x), lb = b.label.at<int>(y, x);
      arm_px += la >= 0;
      label_differs += la != lb;
      depth_differs += la >= 0 && la == lb && std::abs(a.depth.at<float>(y, x) - b.depth.at<float>(y, x)) > 0.01f;
    }
  ASSERT_GT(arm_px, 5000) << "the links should cover part of the image";
  EXPECT_LT(label_differs, arm_px / 20) << label_differs << " of " << arm_px << " arm pixels differ in label";
  EXPECT_LT(depth_differs, arm_px / 50) << depth_differs << " of " << arm_px << " arm pixels differ in depth";
  // No shift: the links' regions have the same centroids on average (a
  // pixel-centre slip of the small camera would move them all alike; one
  // link alone moves by a few tenths where another link cuts its region).
  double dx = 0, dy = 0, area = 0;
  for (int l = 0; l < arm.num_links(); ++l) {
    const cv::Moments ma = cv::moments(a.label == l, true), mb = cv::moments(b.label == l, true);
    if (ma.m00 < 200 || mb.m00 < 200) continue;
    dx += ma.m00 * (mb.m10 / mb.m00 - ma.m10 / ma.m00);
    dy += ma.m00 * (mb.m01 / mb.m00 - ma.m01 / ma.m00);
    area += ma.m00;
  }
  ASSERT_GT(area, 0);
  EXPECT_LT(std::abs(dx / area), 0.3) << "x shift of the half-resolution render";
  EXPECT_LT(std::abs(dy / area), 0.3) << "y shift of the half-resolution render";
  EngineParams bad;
  bad.occlusion_downsample = 0;
  EXPECT_THROW_MSG(TemplateEngine(arm, cam, bad, "cpu"), FormatError, "occlusion_downsample");
}

TEST(EngineAgreement, BestSelectionOnDeviceMatchesReference) {
  // Same scores in both (identical templates and a distance image with
  // integer values: no rounding boundary), so the best must agree exactly.
  std::mt19937 rng(test::test_seed() + 1);
  Arm arm = test::random_arm(rng, 3);
  Camera cam = test::test_camera();
  EngineParams params;
  params.min_inliers = 10;
  TemplateEngine cpu(arm, cam, params, "cpu"), dev(arm, cam, params, "");
  std::vector<std::vector<Pose>> hyps(3);
  for (int l = 0; l < 3; ++l) {
    Pose c = test::random_pose_in_view(rng);
    for (int h = 0; h < 200; ++h) hyps[l].push_back(test::perturb(rng, c, 5.0, 5.0));
  }
  cv::Mat dist(cam.height(), cam.width(), CV_32F);
  cv::randu(dist, 0, 12);
  dist.forEach<float>([](float& v, const int*) { v = std::floor(v); });
  ScoreResult a = cpu.score(dist, hyps), b = dev.score(dist, hyps);
  EXPECT_EQ(a.best, b.best);
}

// The host's bounds: a segment it calls certain has that class at every
// hypothesis of the set, one it calls short is short at every hypothesis,
// and tight sets leave most segments certain.
TEST(ContourBounds, CertainSegmentsKeepTheirClassAtEveryHypothesis) {
  const unsigned seed = test::test_seed() + 2;
  std::mt19937 rng(seed);
  SCOPED_TRACE("LINKTRACK_TEST_SEED=" + std::to_string(seed - 2));
  const PinholeF cam = pinhole_of(test::test_camera());
  uint32_t far_shorts = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const float spacing = 2.0f + trial % 3;
    const bool far = trial % 4 == 1;  // a fine sphere 1-2.4 m away: many segments under the spacing
    const Mesh mesh = far ? test::uv_sphere(0.04f, 24, 48) : test::random_mesh(rng);
    const ContourTable table = pack_contour_table(mesh, 35.0);
    Pose centre = test::random_pose_in_view(rng);
    if (far) centre.translation() *= 4.0;
    const double spread_deg = std::vector<double>{0.0, 1.0, 5.0, 40.0}[trial % 4];
    std::vector<PoseF> hyps;
    std::vector<std::array<float, 3>> centres;
    for (int h = 0; h < 100; ++h) {
      hyps.push_back(pose_to_float(test::perturb(rng, centre, spread_deg, spread_deg)));
      centres.push_back(camera_centre(hyps.back()));
    }
    const ContourBounds b = contour_bounds(table, hyps, cam, spacing, 0.01f);
    // Always short: the reference's projection says so at every hypothesis.
    uint32_t shorts = 0;
    for (uint32_t i = 0; i < table.segments.size(); ++i) {
      if (!detail::test_bit(b.always_short, i)) continue;
      ++shorts;
      const PackedSegment& s = table.segments[i];
      for (const PoseF& T : hyps) {
        const auto a = detail::project_point(T.r, T.t, s.p0, cam, 0.01f), e = detail::project_point(T.r, T.t, s.p1, cam, 0.01f);
        ASSERT_TRUE(a.ok && e.ok) << "segment " << i;
        ASSERT_LT(std::hypot(e.u - a.u, e.v - a.v), spacing) << "segment " << i << ", trial " << trial;
      }
    }
    if (far) far_shorts += shorts;
    ASSERT_EQ(b.contour.size(), table.words());
    uint32_t listed = 0, creases = 0;
    for (uint32_t i = 0; i < table.segments.size(); ++i) {
      const bool uncertain = detail::test_bit(b.uncertain, i), always = detail::test_bit(b.contour, i);
      EXPECT_FALSE(uncertain && always) << "segment " << i;
      if (uncertain) {
        ASSERT_LT(listed, b.list.size());
        EXPECT_EQ(b.list[listed], i);
        EXPECT_EQ(b.first[i >> 5] + __builtin_popcount(b.uncertain[i >> 5] & ((1u << (i & 31u)) - 1u)), listed);
        creases += (table.segments[i].v1 & kSegmentCrease) != 0;
        EXPECT_EQ((table.segments[i].v1 & kSegmentCrease) != 0, listed < b.crease_count) << "creases come first";
        ++listed;
        continue;
      }
      for (const auto& c : centres)
        ASSERT_EQ(segment_is_contour(table.segments[i], c), always) << "segment " << i << ", trial " << trial;
    }
    EXPECT_EQ(listed, b.list.size());
    EXPECT_EQ(creases, b.crease_count);
    if (spread_deg <= 1.0)
      EXPECT_LT(b.list.size(), table.segments.size() / 2) << "a tight set should leave most segments certain";
  }
  EXPECT_GT(far_shorts, 0u) << "far away, some segments should be short at every hypothesis";
}

TEST(Viewpoints, GridAroundPredictedPose) {
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0.1, 0, 0.5);
  ViewpointGrid g;
  g.A = 2, g.B = 3, g.delta_deg = 2.0;
  Eigen::Vector3d pivot(0, 0, 0.02);
  auto H = viewpoint_hypotheses(T, pivot, g);
  ASSERT_EQ(static_cast<int>(H.size()), 5 * 7);
  EXPECT_TRUE(H[g.index(0, 0)].isApprox(T));
  for (int a = -2; a <= 2; ++a)
    for (int b = -3; b <= 3; ++b) {
      const Pose& h = H[g.index(a, b)];
      // The pivot stays put; the rotation angle grows with the grid offset.
      EXPECT_LT((h * pivot - T * pivot).norm(), 1e-12);
      const double expect = std::hypot(a, b) * 2.0;
      EXPECT_NEAR(rotation_angle(h, T) * 180 / M_PI, expect, 0.05 * expect + 1e-9);
    }
}

TEST(Viewpoints, JointConeCoversTheConeAboutTheProximalPoint) {
  Link link;
  link.proximal = Eigen::Vector3d(0.01, 0, -0.04);
  link.distal = Eigen::Vector3d(-0.01, 0.005, 0.045);
  Pose T = Pose::Identity();
  T.linear() = exp_so3(Eigen::Vector3d(0.3, -0.5, 0.2));
  T.translation() = Eigen::Vector3d(0.02, -0.03, 0.4);
  const Eigen::Vector3d parent_axis = Eigen::Vector3d(0.2, 1.0, 0.1).normalized();
  const double max_bend = 35.0, step = 5.0;
  const auto H = joint_cone_hypotheses(T, link, parent_axis, max_bend, step);
  ASSERT_GT(H.size(), 100u);
  EXPECT_TRUE(H[0].isApprox(T)) << "the first hypothesis is the guess";
  std::vector<Eigen::Vector3d> axes;
  for (size_t h = 1; h < H.size(); ++h) {
    // The proximal point stays, the axis is in the cone, the roll is the guess's carried over.
    EXPECT_LT((H[h] * link.proximal - T * link.proximal).norm(), 1e-12);
    const Eigen::Vector3d a = H[h].linear() * link.axis();
    EXPECT_LE(std::acos(std::clamp(a.dot(parent_axis), -1.0, 1.0)) * 180 / M_PI, max_bend + 1e-6);
    const Eigen::Matrix3d R = rotation_between(T.linear() * link.axis(), a) * T.linear();
    EXPECT_TRUE(H[h].linear().isApprox(R, 1e-9));
    axes.push_back(a);
  }
  // Every direction of the cone has a hypothesis within a step of it.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  int tried = 0;
  while (tried < 500) {
    const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    if (std::acos(std::clamp(d.dot(parent_axis), -1.0, 1.0)) * 180 / M_PI > max_bend) continue;
    ++tried;
    double nearest = 180;
    for (const auto& a : axes) nearest = std::min(nearest, std::acos(std::clamp(a.dot(d), -1.0, 1.0)) * 180 / M_PI);
    EXPECT_LT(nearest, step) << "direction " << d.transpose();
  }
  EXPECT_THROW(joint_cone_hypotheses(T, link, parent_axis, max_bend, 0.0), FormatError);
}

}  // namespace
}  // namespace linktrack
