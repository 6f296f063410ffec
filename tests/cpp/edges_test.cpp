// Image edges: what is kept, what is dropped as clutter, the distance image,
// undistortion, unusable images, and the time per frame on the sample.
#include "linktrack/edges.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <opencv2/imgproc.hpp>
#include <random>
#include <tuple>

#include "engine_fixtures.h"
#include "linktrack/error.h"
#include "linktrack/sequence.h"
#include "test_util.h"

namespace linktrack {
namespace {

// A grey scene: a bright rectangle (long edges) and a few 2x2 specks (clutter).
cv::Mat scene(int w = 640, int h = 480) {
  cv::Mat im(h, w, CV_8UC3, cv::Scalar(60, 60, 60));
  cv::rectangle(im, cv::Rect(200, 150, 240, 180), cv::Scalar(200, 200, 200), cv::FILLED);
  for (int i = 0; i < 5; ++i)
    cv::rectangle(im, cv::Rect(40 + 100 * i, 60, 2, 2), cv::Scalar(220, 220, 220), cv::FILLED);
  return im;
}

TEST(EdgeExtractor, KeepsLongEdgesDropsSpecksAndMeasuresDistance) {
  EdgeExtractor ex(test::test_camera());
  EdgeResult r = ex.process(scene());
  ASSERT_TRUE(r.ok) << r.problem;
  ASSERT_EQ(r.distance.type(), CV_32F);
  ASSERT_EQ(r.distance.size(), cv::Size(640, 480));
  ASSERT_EQ(r.edges.type(), CV_8U);
  ASSERT_EQ(r.grey.type(), CV_8U);
  // The rectangle's left side lies between x = 199 and 200: an edge pixel within a pixel of it.
  EXPECT_LE(r.distance.at<float>(240, 200), 1.0f);
  EXPECT_LE(r.distance.at<float>(240, 199), 1.0f);
  // 10 px inside the rectangle (its nearest side is the left one).
  EXPECT_NEAR(r.distance.at<float>(240, 210), 10.f, 1.1f);
  // The specks are dropped: near them the distance is that to the rectangle (or the clamp).
  EXPECT_GT(r.distance.at<float>(61, 141), 40.f);
  EXPECT_EQ(r.edges.at<uint8_t>(60, 140), 0);
  EXPECT_GE(r.dropped_segments, 5);
  // Far from everything: clamped.
  EXPECT_FLOAT_EQ(r.distance.at<float>(470, 10), 50.f);
  double mx = 0;
  cv::minMaxLoc(r.distance, nullptr, &mx);
  EXPECT_LE(mx, 50.0);

  // With min_segment_px = 0 the specks stay.
  EdgeParams p;
  p.min_segment_px = 0;
  EdgeResult all = EdgeExtractor(test::test_camera(), p).process(scene());
  EXPECT_LT(all.distance.at<float>(61, 141), 2.f);
  EXPECT_GT(all.edge_pixels, r.edge_pixels);
}

// Results reuse the thread's buffers once their caller lets them go: a
// result that is kept must not change under the next frame's, and a grey
// input must not be written to.
TEST(EdgeExtractor, AKeptResultIsNotOverwritten) {
  EdgeParams p;
  p.directions = true;
  EdgeExtractor ex(test::test_camera(), p);
  const cv::Mat a = scene();
  cv::Mat b(a.size(), a.type(), cv::Scalar::all(0));  // a different frame: the scene moved 37 px right
  a(cv::Rect(0, 0, a.cols - 37, a.rows)).copyTo(b(cv::Rect(37, 0, a.cols - 37, a.rows)));
  const EdgeResult kept = ex.process(a);
  const cv::Mat distance = kept.distance.clone(), direction = kept.direction.clone(), edges = kept.edges.clone(),
                grey = kept.grey.clone();
  for (int i = 0; i < 2; ++i) {
    const EdgeResult other = ex.process(b);
    ASSERT_GT(cv::countNonZero(other.edges != edges), 0) << "the moved frame should differ";
  }
  EXPECT_EQ(cv::countNonZero(kept.distance != distance), 0);
  EXPECT_EQ(cv::countNonZero(kept.edges != edges), 0);
  EXPECT_EQ(cv::countNonZero(kept.grey != grey), 0);
  EXPECT_EQ(cv::countNonZero(kept.direction.reshape(1) != direction.reshape(1)), 0);
  // A dropped result's buffers come back, with the new frame's content.
  { const EdgeResult dropped = ex.process(b); }
  const EdgeResult again = ex.process(a);
  EXPECT_EQ(cv::countNonZero(again.distance != distance), 0);
  // Grey input: processed, left as it was.
  cv::Mat g;
  cv::cvtColor(a, g, cv::COLOR_BGR2GRAY);
  const cv::Mat g0 = g.clone();
  ex.process(g);
  ex.process(b);
  EXPECT_EQ(cv::countNonZero(g != g0), 0);
}

TEST(EdgeExtractor, DistanceIsExactEuclidean) {
  // One vertical edge: the distance at (x, y) is |x - x_edge| within the precise mask's accuracy.
  cv::Mat im(480, 640, CV_8U, cv::Scalar(30));
  im.colRange(320, 640).setTo(200);
  EdgeParams p;
  p.max_distance_px = 1000;
  EdgeResult r = EdgeExtractor(test::test_camera(), p).process(im);
  ASSERT_TRUE(r.ok);
  int edge_x = -1;
  for (int x = 0; x < 640; ++x)
    if (r.edges.at<uint8_t>(240, x)) edge_x = x;
  ASSERT_TRUE(edge_x == 319 || edge_x == 320) << edge_x;
  for (int d : {3, 17, 100})
    EXPECT_NEAR(r.distance.at<float>(240, edge_x - d), static_cast<float>(d), 0.05f) << d;
}

TEST(EdgeExtractor, DirectionsFollowTheNearestEdgeAndTheDistancesAreExact) {
  // A bright square: near its left and right sides the tangent is vertical,
  // near its top and bottom horizontal.
  std::mt19937 rng(test::test_seed());
  cv::Mat im(480, 640, CV_8U, cv::Scalar(30));
  im(cv::Rect(200, 140, 240, 200)).setTo(200);
  // Boxes of clutter of random size around it (not within 20 px of it), to give the transform some work.
  const cv::Rect keep_out(180, 120, 280, 240);
  for (int k = 0; k < 20;) {
    std::uniform_int_distribution<int> x(0, 600), y(0, 440), w(16, 40);
    const cv::Rect box(x(rng), y(rng), w(rng), w(rng));
    if ((box & keep_out).area() > 0) continue;
    cv::rectangle(im, box, cv::Scalar(120), 2);
    ++k;
  }
  EdgeParams plain, with;
  with.directions = true;
  const EdgeResult a = EdgeExtractor(test::test_camera(), plain).process(im);
  const EdgeResult b = EdgeExtractor(test::test_camera(), with).process(im);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_TRUE(a.direction.empty());
  ASSERT_EQ(b.direction.type(), CV_32FC2);
  // Both of the extractor's transforms (with and without the nearest tangent)
  // are exact: against OpenCV's precise one, clamped alike.
  cv::Mat background, reference;
  cv::bitwise_not(a.edges, background);
  cv::distanceTransform(background, reference, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  cv::min(reference, plain.max_distance_px, reference);
  for (const cv::Mat* d : {&a.distance, &b.distance}) {
    double worst = 0;
    cv::minMaxLoc(cv::abs(*d - reference), nullptr, &worst);
    EXPECT_LT(worst, 1e-3);
  }
  // Every pixel's tangent is a unit vector within max_distance_px of an
  // edge, zero beyond (where the distance is clamped).
  for (int y = 0; y < 480; y += 7)
    for (int x = 0; x < 640; x += 7) {
      const cv::Vec2f t = b.direction.at<cv::Vec2f>(y, x);
      const double len = std::hypot(t[0], t[1]);
      if (b.distance.at<float>(y, x) < with.max_distance_px)
        ASSERT_NEAR(len, 1.0, 1e-4) << x << "," << y;
      else  // at the clamp: an edge exactly that far is kept, a farther one is not
        ASSERT_TRUE(len < 1e-4 || std::abs(len - 1.0) < 1e-4) << x << "," << y << ": " << len;
    }
  // Inside the square, 3 px from the middle of a side: the side's direction.
  auto tangent = [&](int x, int y) { return b.direction.at<cv::Vec2f>(y, x); };
  for (const auto& [x, y, horizontal] : std::vector<std::tuple<int, int, bool>>{
           {203, 240, false}, {436, 240, false}, {320, 143, true}, {320, 336, true}}) {
    ASSERT_LE(b.distance.at<float>(y, x), 4.f) << x << "," << y;
    const cv::Vec2f t = tangent(x, y);
    EXPECT_GT(std::abs(horizontal ? t[0] : t[1]), 0.99f) << x << "," << y;
  }
}

TEST(EdgeExtractor, UnusableImagesAreReportedNotThrown) {
  EdgeExtractor ex(test::test_camera());
  auto check = [&](const cv::Mat& im, const std::string& text) {
    EdgeResult r = ex.process(im);
    EXPECT_FALSE(r.ok) << text;
    EXPECT_NE(r.problem.find(text), std::string::npos) << "problem was: " << r.problem;
    ASSERT_EQ(r.distance.size(), cv::Size(640, 480));
    ASSERT_EQ(r.distance.type(), CV_32F);
    double lo = 0, hi = 0;
    cv::minMaxLoc(r.distance, &lo, &hi);
    EXPECT_EQ(lo, 50.0);
    EXPECT_EQ(hi, 50.0);
    EXPECT_EQ(cv::countNonZero(r.edges), 0);
  };
  check(cv::Mat(), "empty");
  check(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)), "blank");
  cv::Mat nearly(480, 640, CV_8U, cv::Scalar(100));
  nearly.at<uint8_t>(10, 10) = 103;
  check(nearly, "blank");
  check(cv::Mat(240, 320, CV_8UC3, cv::Scalar(0, 0, 0)), "320x240");
  check(cv::Mat(480, 640, CV_32F, cv::Scalar(0)), "8-bit");
  check(cv::Mat(480, 640, CV_8UC2, cv::Scalar(0, 0)), "channels");
  // A uniform but textured-free image with contrast is fine, just empty.
  cv::Mat ramp(480, 640, CV_8U);
  for (int x = 0; x < 640; ++x) ramp.col(x).setTo(x * 40 / 640);
  EdgeResult r = ex.process(ramp);
  EXPECT_TRUE(r.ok) << r.problem;
}

TEST(EdgeExtractor, BadParametersNameTheField) {
  EdgeParams p;
  p.blur_sigma = -1;
  EXPECT_THROW_MSG(EdgeExtractor(test::test_camera(), p), FormatError, "blur_sigma");
  p = {};
  p.canny_high = 10;
  EXPECT_THROW_MSG(EdgeExtractor(test::test_camera(), p), FormatError, "canny_high");
  p = {};
  p.max_distance_px = 0;
  EXPECT_THROW_MSG(EdgeExtractor(test::test_camera(), p), FormatError, "max_distance_px");
  p = {};
  p.min_segment_px = -3;
  EXPECT_THROW_MSG(EdgeExtractor(test::test_camera(), p), FormatError, "min_segment_px");
}

TEST(EdgeExtractor, UndistortsSoThatPinholeProjectionHitsTheEdges) {
  // Bright discs drawn where the distorted camera sees 3D points near the
  // image corners (where k1 moves them by many pixels): after process() their
  // edge rings are centred on the pinhole projections.
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1;
  Camera cam(K, {-0.3, 0.1, 0.0, 0.0, 0.0}, 640, 480);
  EdgeExtractor ex(cam);
  EXPECT_FALSE(ex.pinhole().has_distortion());
  EXPECT_EQ(ex.pinhole().K(), K);
  std::vector<Eigen::Vector3d> pts = {{-0.5, -0.36, 1.0}, {0.5, 0.36, 1.0}, {0.5, -0.3, 1.0}, {0.0, 0.0, 1.0}};
  cv::Mat im(480, 640, CV_8U, cv::Scalar(40));
  for (const auto& P : pts) {
    Eigen::Vector2d d = cam.project(P);
    cv::circle(im, cv::Point(cvRound(d.x()), cvRound(d.y())), 7, cv::Scalar(220), cv::FILLED);
  }
  EdgeResult r = ex.process(im);
  ASSERT_TRUE(r.ok) << r.problem;
  for (const auto& P : pts) {
    Eigen::Vector2d want = cam.project_pinhole(P), distorted = cam.project(P);
    // Centroid of the edge pixels in a window about the expected centre.
    double sx = 0, sy = 0;
    int n = 0;
    for (int y = std::max(0, int(want.y()) - 15); y < std::min(480, int(want.y()) + 16); ++y)
      for (int x = std::max(0, int(want.x()) - 15); x < std::min(640, int(want.x()) + 16); ++x)
        if (r.edges.at<uint8_t>(y, x)) sx += x, sy += y, ++n;
    ASSERT_GT(n, 20) << "no ring near " << want.transpose() << " (distorted at " << distorted.transpose() << ")";
    EXPECT_NEAR(sx / n, want.x(), 1.0);
    EXPECT_NEAR(sy / n, want.y(), 1.0);
  }
  // The corner points moved by more than the ring's size: the test would fail without undistortion.
  EXPECT_GT((cam.project(pts[0]) - cam.project_pinhole(pts[0])).norm(), 15.0);
}

// The tracker looks for edges only about the arm's predicted image: inside
// that region the result is the whole image's (but near its border, where
// the blur, Canny's links and the chains' lengths see less), outside there
// are none. With and without undistortion.
TEST(EdgeExtractor, ARegionOfInterestMatchesTheWholeImageInside) {
  std::mt19937 rng(5);
  cv::Mat im(480, 640, CV_8UC3, cv::Scalar(70, 90, 80));
  std::uniform_int_distribution<int> X(0, 639), Y(0, 479), R(5, 60), C(0, 255);
  for (int i = 0; i < 60; ++i)
    cv::circle(im, cv::Point(X(rng), Y(rng)), R(rng), cv::Scalar(C(rng), C(rng), C(rng)), i % 3 ? cv::FILLED : 2);
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1;
  const cv::Rect roi(150, 100, 300, 250);
  for (const bool distorted : {false, true}) {
    SCOPED_TRACE(distorted ? "distorted" : "pinhole");
    Camera cam(K, distorted ? std::vector<double>{-0.2, 0.05, 0, 0, 0} : std::vector<double>{}, 640, 480);
    EdgeParams p;
    p.directions = true;
    EdgeExtractor ex(cam, p);
    const EdgeResult all = ex.process(im);
    const cv::Mat all_edges = all.edges.clone(), all_distance = all.distance.clone(), all_direction = all.direction.clone();
    const EdgeResult same = ex.process(im, cv::Rect(-10, -10, 700, 500));  // clipped to the whole image
    EXPECT_EQ(cv::countNonZero(same.edges != all_edges), 0);
    EXPECT_EQ(cv::countNonZero(same.distance != all_distance), 0);
    const EdgeResult part = ex.process(im, roi);
    ASSERT_TRUE(part.ok);
    int outside_wrong = 0, inner = 0, edge_diff = 0, near = 0, dist_diff = 0, far_diff = 0;
    for (int y = 0; y < 480; ++y)
      for (int x = 0; x < 640; ++x) {
        const bool in = roi.contains(cv::Point(x, y));
        if (!in) {
          outside_wrong += part.edges.at<uchar>(y, x) != 0 || part.distance.at<float>(y, x) != p.max_distance_px ||
                           part.direction.at<cv::Vec2f>(y, x) != cv::Vec2f(0, 0);
          continue;
        }
        const int border = std::min({x - roi.x, roi.x + roi.width - 1 - x, y - roi.y, roi.y + roi.height - 1 - y});
        if (border < 24) continue;  // a chain cut by the border may fall below min_segment_px
        ++inner;
        edge_diff += part.edges.at<uchar>(y, x) != all_edges.at<uchar>(y, x);
        const float d = all_distance.at<float>(y, x);
        if (d < border - 24) {
          ++near;
          dist_diff += std::abs(part.distance.at<float>(y, x) - d) > 1e-4f;
          far_diff += std::abs(part.distance.at<float>(y, x) - d) > 1.5f;
        }
      }
    EXPECT_EQ(outside_wrong, 0);
    EXPECT_GT(cv::countNonZero(all_edges(roi)), 2000);
    EXPECT_LE(edge_diff, inner / 2000) << edge_diff << " of " << inner;
    EXPECT_GT(near, inner / 2);
    EXPECT_LE(dist_diff, near / 200) << dist_diff << " of " << near;
    EXPECT_LE(far_diff, near / 1000) << far_diff << " of " << near;
    EXPECT_LT(part.edge_pixels, all.edge_pixels);
  }
}

// The fast paths (grouping in parallel bands joined after, tangents written
// only at edge pixels, the transform bounded by max_distance_px) against the
// straightforward computation of the same definitions, on random colour
// images, with and without a region: the groups from
// cv::connectedComponentsWithStats over the raw Canny edges (the stage with
// min_segment_px 0), the distance and nearest edge pixel by brute force.
TEST(EdgeExtractor, FastPathsEqualTheStraightforwardOnes) {
  const unsigned seed = test::test_seed();
  std::mt19937 rng(seed);
  const int W = 200, H = 150;
  Eigen::Matrix3d K;
  K << 180, 0, 99.5, 0, 180, 74.5, 0, 0, 1;
  const Camera cam(K, {}, W, H);
  for (int trial = 0; trial < 4; ++trial) {
    SCOPED_TRACE("seed " + std::to_string(seed) + ", trial " + std::to_string(trial));
    cv::Mat im(H, W, CV_8UC3, cv::Scalar(70, 90, 80));
    std::uniform_int_distribution<int> X(0, W - 1), Y(0, H - 1), R(2, 30), C(0, 255);
    for (int i = 0; i < 25; ++i)
      cv::circle(im, cv::Point(X(rng), Y(rng)), R(rng), cv::Scalar(C(rng), C(rng), C(rng)), i % 3 ? cv::FILLED : 1);
    cv::Mat noise(H, W, CV_8UC3);
    cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(6));
    im += noise;
    const cv::Rect whole(0, 0, W, H);
    const cv::Rect region(X(rng) / 4, Y(rng) / 4, W / 2 + X(rng) / 3, H / 2 + Y(rng) / 3);
    for (const cv::Rect roi : {whole, region & whole}) {
      SCOPED_TRACE(roi == whole ? "whole image" : "region");
      EdgeParams p;
      p.directions = true;
      p.max_distance_px = 12 + trial * 9;  // far enough for chains of pixels, near enough to cut
      EdgeParams raw_params = p;
      raw_params.min_segment_px = 0;
      const EdgeResult r = EdgeExtractor(cam, p).process(im, roi);
      const EdgeResult raw = EdgeExtractor(cam, raw_params).process(im, roi);
      ASSERT_TRUE(r.ok && raw.ok);
      // Canny: as one call of each filter over the region (widened by the
      // blur's reach, blurred in a buffer of its own) computes it.
      {
        const int reach = static_cast<int>(std::ceil(2 * p.blur_sigma)) + 1;
        const cv::Rect wide = cv::Rect(roi.x - reach, roi.y - reach, roi.width + 2 * reach, roi.height + 2 * reach) & whole;
        cv::Mat smooth, gx3, gy3;
        cv::GaussianBlur(im(wide).clone(), smooth, cv::Size(2 * reach - 1, 2 * reach - 1), p.blur_sigma, p.blur_sigma,
                         cv::BORDER_REPLICATE);
        const cv::Mat inner = roi == whole ? smooth : smooth(cv::Rect(roi.x - wide.x, roi.y - wide.y, roi.width, roi.height));
        cv::Sobel(inner, gx3, CV_16S, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
        cv::Sobel(inner, gy3, CV_16S, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
        cv::Mat gx(inner.size(), CV_16S), gy(inner.size(), CV_16S), canny;
        for (int y = 0; y < inner.rows; ++y)
          for (int x = 0; x < inner.cols; ++x) {
            const cv::Vec3s a = gx3.at<cv::Vec3s>(y, x), b = gy3.at<cv::Vec3s>(y, x);
            int best = 0;
            for (int c = 1; c < 3; ++c)
              if (a[c] * a[c] + b[c] * b[c] > a[best] * a[best] + b[best] * b[best]) best = c;
            gx.at<short>(y, x) = a[best];
            gy.at<short>(y, x) = b[best];
          }
        cv::Canny(gx, gy, canny, p.canny_low, p.canny_high, true);
        EXPECT_EQ(cv::countNonZero(raw.edges(roi) != canny), 0);
      }
      // Grouping: every 8-connected group of raw edges with at least min_segment_px pixels, no other.
      cv::Mat labels, stats, centroids;
      const int n = cv::connectedComponentsWithStats(raw.edges(roi), labels, stats, centroids, 8, CV_32S);
      cv::Mat expected = cv::Mat::zeros(H, W, CV_8U);
      int groups = 0, dropped = 0, pixels = 0;
      for (int y = 0; y < roi.height; ++y)
        for (int x = 0; x < roi.width; ++x) {
          const int l = labels.at<int>(y, x);
          if (l > 0 && stats.at<int>(l, cv::CC_STAT_AREA) >= p.min_segment_px) expected.at<uchar>(y + roi.y, x + roi.x) = 255;
        }
      for (int l = 1; l < n; ++l) {
        const int area = stats.at<int>(l, cv::CC_STAT_AREA);
        if (area >= p.min_segment_px) ++groups, pixels += area;
        else ++dropped;
      }
      ASSERT_GT(groups, 3);
      EXPECT_EQ(cv::countNonZero(r.edges != expected), 0);
      EXPECT_EQ(r.segments, groups);
      EXPECT_EQ(r.dropped_segments, dropped);
      EXPECT_EQ(r.edge_pixels, pixels);
      // Distance and direction: the nearest kept edge pixel inside the region
      // (of equally near ones the lowest column, then the lowest row).
      std::vector<cv::Point> kept;
      for (int x = 0; x < W; ++x)
        for (int y = 0; y < H; ++y)
          if (r.edges.at<uchar>(y, x)) kept.push_back({x, y});
      const float max_d = static_cast<float>(p.max_distance_px);
      int wrong_distance = 0, wrong_direction = 0;
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          int best = -1, best_d2 = 0;
          if (roi.contains({x, y}))
            for (size_t i = 0; i < kept.size(); ++i) {
              const int d2 = (kept[i].x - x) * (kept[i].x - x) + (kept[i].y - y) * (kept[i].y - y);
              if (best < 0 || d2 < best_d2) best = static_cast<int>(i), best_d2 = d2;
            }
          const bool within = best >= 0 && std::sqrt(static_cast<float>(best_d2)) <= max_d;
          const float d = within ? std::sqrt(static_cast<float>(best_d2)) : max_d;
          wrong_distance += r.distance.at<float>(y, x) != d;
          const cv::Vec2f t = within ? r.direction.at<cv::Vec2f>(kept[best]) : cv::Vec2f(0.f, 0.f);
          wrong_direction += r.direction.at<cv::Vec2f>(y, x) != t;
        }
      EXPECT_EQ(wrong_distance, 0);
      EXPECT_EQ(wrong_direction, 0);
      // At the edge pixels: unit tangents.
      for (const cv::Point& e : kept) ASSERT_NEAR(cv::norm(r.direction.at<cv::Vec2f>(e)), 1.0, 1e-4);
    }
  }
}

// The sample frame's edges do not depend on the thread count (the stage's
// parts run in parallel bands); its timing is `linktrack bench edges`'.
TEST(EdgeExtractor, SampleFrameIsTheSameOnOneThreadAndOnAll) {
  const std::string dir = test::shared_dir();
  if (dir.empty()) GTEST_SKIP() << "no shared folder";
  Sequence seq = Sequence::open(dir + "/data/sample-snake8");
  EdgeExtractor ex(seq.camera());
  const cv::Mat im = seq.image(10);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const EdgeResult one = ex.process(im);
  const cv::Mat e1 = one.edges.clone(), d1 = one.distance.clone();
  cv::setNumThreads(std::max(threads, 2));
  const EdgeResult all = ex.process(im);
  cv::setNumThreads(threads);
  ASSERT_TRUE(one.ok) << one.problem;
  EXPECT_GT(one.edge_pixels, 500);
  EXPECT_EQ(one.edge_pixels, all.edge_pixels);
  EXPECT_EQ(one.segments, all.segments);
  EXPECT_EQ(cv::norm(e1, all.edges, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(d1, all.distance, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace linktrack
