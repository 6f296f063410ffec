// The renderer (render.h): the device path against the C++ reference on fresh
// random scenes, both against geometry computed here in double precision
// (silhouettes, the pixel-centre and supersampling conventions, depth of
// planes, near-plane clipping, shading), determinism and bad input.
//
// Budgets. Both paths snap vertices to 1/256 sample and test coverage in
// exact integers, so they differ only where a float rounds differently on the
// device (lavapipe rounds like the CPU: there they agree to the bit). Such a
// difference moves a snapped vertex by one step, so a label may differ only at
// a pixel whose centre lies within kEdgeTolPx of a projected triangle edge, or
// where two surfaces meet at equal depth; at most kLabelBudget of the covered
// pixels (plus 2) may do so. Depth agrees within 1e-5 relative where labels
// agree; colour within 3 grey levels away from label boundaries.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>

#include "linktrack/error.h"
#include "linktrack/mesh.h"
#include "linktrack/pose.h"
#include "linktrack/render.h"
#include "linktrack/sequence.h"
#include "test_util.h"

namespace linktrack {
namespace {

constexpr double kEdgeTolPx = 0.01;     // 1/256 sample of snapping is < 0.004 px
constexpr double kLabelBudget = 1e-3;   // of the covered pixels
constexpr double kDepthRelTol = 1e-5;
constexpr int kColorTol = 3;

using MeshPtr = std::shared_ptr<const Mesh>;

MeshPtr cube_mesh(float size, Eigen::Vector3f offset = Eigen::Vector3f::Zero()) {
  return std::make_shared<Mesh>(Mesh::from_triangles(test::cube_corners(size, offset), "cube"));
}

// A flat square in the mesh's z = 0 plane, [-h, h]^2, two triangles (open).
MeshPtr square_mesh(float h) {
  std::vector<Eigen::Vector3f> c = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  return std::make_shared<Mesh>(Mesh::from_triangles(c, "square"));
}

// Random triangles inside a box of side `size` around the origin (an open, self-intersecting soup).
MeshPtr soup_mesh(std::mt19937& rng, int n, float size) {
  std::uniform_real_distribution<float> u(-0.5f * size, 0.5f * size);
  std::vector<Eigen::Vector3f> c;
  for (int i = 0; i < 3 * n; ++i) c.push_back({u(rng), u(rng), u(rng)});
  return std::make_shared<Mesh>(Mesh::from_triangles(c, "soup"));
}

Camera make_camera(double fx, double fy, double skew, double cx, double cy, int w, int h) {
  Eigen::Matrix3d K;
  K << fx, skew, cx, 0, fy, cy, 0, 0, 1;
  return Camera(K, {}, w, h);
}

Pose pose_at(const Eigen::Vector3d& t, const Eigen::Vector3d& axis_angle = Eigen::Vector3d::Zero()) {
  Pose T = Pose::Identity();
  T.linear() = exp_so3(axis_angle);
  T.translation() = t;
  return T;
}

Eigen::Vector2d project(const Camera& cam, const Eigen::Vector3d& p) {
  const Eigen::Matrix3d& K = cam.K();
  return {K(0, 0) * p.x() / p.z() + K(0, 1) * p.y() / p.z() + K(0, 2), K(1, 1) * p.y() / p.z() + K(1, 2)};
}

// Projected triangles of one mesh (every vertex must be in front of the camera).
std::vector<std::array<Eigen::Vector2d, 3>> projected(const Camera& cam, const Mesh& m, const Pose& T) {
  std::vector<std::array<Eigen::Vector2d, 3>> out;
  for (const Triangle& t : m.triangles()) {
    std::array<Eigen::Vector2d, 3> q;
    for (int k = 0; k < 3; ++k) q[k] = project(cam, T * m.vertices()[t.v[k]].cast<double>());
    out.push_back(q);
  }
  return out;
}

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

bool in_triangle(const std::array<Eigen::Vector2d, 3>& t, const Eigen::Vector2d& p) {
  double e[3];
  for (int k = 0; k < 3; ++k) e[k] = cross2(t[(k + 1) % 3] - t[k], p - t[k]);
  return (e[0] >= 0 && e[1] >= 0 && e[2] >= 0) || (e[0] <= 0 && e[1] <= 0 && e[2] <= 0);
}

double segment_distance(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = b - a;
  const double L2 = d.squaredNorm();
  const double t = L2 > 0 ? std::clamp((p - a).dot(d) / L2, 0.0, 1.0) : 0.0;
  return (a + t * d - p).norm();
}

double edge_distance(const std::vector<std::array<Eigen::Vector2d, 3>>& tris, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) best = std::min(best, segment_distance(t[k], t[(k + 1) % 3], p));
  return best;
}

// Convex hull (monotone chain), counter-clockwise in (u, v).
std::vector<Eigen::Vector2d> convex_hull(std::vector<Eigen::Vector2d> p) {
  std::sort(p.begin(), p.end(),
            [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  std::vector<Eigen::Vector2d> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 1] - h[k - 2], p[i] - h[k - 2]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross2(h[k - 1] - h[k - 2], p[i] - h[k - 2]) <= 0) --k;
    h[k++] = p[i];
  }
  h.resize(k - 1);
  return h;
}

bool in_convex(const std::vector<Eigen::Vector2d>& h, const Eigen::Vector2d& p) {
  for (size_t k = 0; k < h.size(); ++k)
    if (cross2(h[(k + 1) % h.size()] - h[k], p - h[k]) < 0) return false;
  return true;
}

double polygon_distance(const std::vector<Eigen::Vector2d>& h, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < h.size(); ++k) best = std::min(best, segment_distance(h[k], h[(k + 1) % h.size()], p));
  return best;
}

struct Scene {
  Camera camera;
  std::vector<MeshPtr> meshes;
  std::vector<Pose> poses;
  std::vector<Material> materials;
  Light light;
  cv::Mat background;
  int supersample = 2;
  std::string describe() const {
    std::ostringstream s;
    s << meshes.size() << " meshes, " << camera.to_string() << ", supersample " << supersample;
    return s.str();
  }
};

Scene random_scene(std::mt19937& rng, bool with_link) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene sc;
  const int w = 150 + static_cast<int>(u(rng) * 60), h = 110 + static_cast<int>(u(rng) * 50);
  const double f = 150 + 150 * u(rng);
  sc.camera = make_camera(f, f * (0.9 + 0.2 * u(rng)), 4 * u(rng) - 2, 0.5 * w + 10 * u(rng) - 5,
                          0.5 * h + 10 * u(rng) - 5, w, h);
  sc.supersample = 1 + static_cast<int>(u(rng) * 3);
  const int n = 2 + static_cast<int>(u(rng) * 4);
  const std::string link = test::shared_dir() + "/data/sample-snake8/arm/meshes/link0.stl";
  for (int i = 0; i < n; ++i) {
    const double kind = u(rng);
    if (i == 0 && with_link)
      sc.meshes.push_back(std::make_shared<Mesh>(Mesh::load(link, {3.0})));  // 3x: some 0.3 m
    else if (kind < 0.5)
      sc.meshes.push_back(cube_mesh(static_cast<float>(0.1 + 0.3 * u(rng)), Eigen::Vector3f::Constant(-0.15f)));
    else
      sc.meshes.push_back(soup_mesh(rng, 10 + static_cast<int>(u(rng) * 30), static_cast<float>(0.2 + 0.3 * u(rng))));
    const double z = 0.6 + 1.4 * u(rng);
    const Eigen::Vector3d t((u(rng) - 0.5) * 0.5 * z * w / f, (u(rng) - 0.5) * 0.5 * z * h / f, z);
    sc.poses.push_back(pose_at(t, Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 6.0));
    Material m;
    m.albedo = Eigen::Vector3f(u(rng), u(rng), u(rng)).cwiseMax(0.1f);
    m.specular = static_cast<float>(u(rng) * 0.5);
    m.shininess = static_cast<float>(4 + u(rng) * 60);
    sc.materials.push_back(m);
  }
  sc.light.position_cam = Eigen::Vector3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f);
  sc.light.ambient = static_cast<float>(0.1 + 0.3 * u(rng));
  sc.background.create(h, w, CV_8UC3);
  cv::randu(sc.background, 0, 255);
  return sc;
}

// Label mismatches between two renders, and whether each is explained.
struct LabelComparison {
  int covered = 0, mismatched = 0, unexplained = 0, depth_bad = 0;
  std::string first_problem;
};

LabelComparison compare_depth_labels(const Scene& sc, const RenderOutput& a, const RenderOutput& b) {
  LabelComparison c;
  std::vector<std::vector<std::array<Eigen::Vector2d, 3>>> tris(sc.meshes.size());
  for (size_t m = 0; m < sc.meshes.size(); ++m) tris[m] = projected(sc.camera, *sc.meshes[m], sc.poses[m]);
  for (int i = 0; i < a.label.rows; ++i)
    for (int j = 0; j < a.label.cols; ++j) {
      const int la = a.label.at<int>(i, j), lb = b.label.at<int>(i, j);
      const float za = a.depth.at<float>(i, j), zb = b.depth.at<float>(i, j);
      c.covered += la >= 0;
      if (la == lb) {
        const bool ok = la < 0 ? (std::isinf(za) && std::isinf(zb)) : std::abs(za - zb) <= kDepthRelTol * za;
        if (!ok) {
          if (c.first_problem.empty())
            c.first_problem = "depth " + std::to_string(za) + " vs " + std::to_string(zb) + " at (" +
                              std::to_string(i) + ", " + std::to_string(j) + ")";
          ++c.depth_bad;
        }
        continue;
      }
      ++c.mismatched;
      const bool tie = la >= 0 && lb >= 0 && std::abs(za - zb) <= kDepthRelTol * za;
      double d = std::numeric_limits<double>::infinity();
      for (int l : {la, lb})
        if (l >= 0) d = std::min(d, edge_distance(tris[l], Eigen::Vector2d(j, i)));
      if (!tie && !(d <= kEdgeTolPx)) {
        if (c.first_problem.empty())
          c.first_problem = "label " + std::to_string(la) + " vs " + std::to_string(lb) + " at (" + std::to_string(i) +
                            ", " + std::to_string(j) + "), " + std::to_string(d) + " px from an edge";
        ++c.unexplained;
      }
    }
  return c;
}

void expect_same_render(const Scene& sc, const RenderOutput& cpu, const RenderOutput& dev, bool color) {
  const LabelComparison c = compare_depth_labels(sc, cpu, dev);
  EXPECT_EQ(c.unexplained, 0) << c.first_problem << "; " << sc.describe();
  EXPECT_EQ(c.depth_bad, 0) << c.first_problem << "; " << sc.describe();
  EXPECT_LE(c.mismatched, 2 + kLabelBudget * c.covered) << sc.describe();
  if (!color) return;
  // Colour: within kColorTol wherever the 3x3 label neighbourhood is one label.
  int bad_interior = 0, bad_boundary = 0;
  const cv::Mat& L = cpu.label;
  for (int i = 0; i < L.rows; ++i)
    for (int j = 0; j < L.cols; ++j) {
      int diff = 0;
      for (int k = 0; k < 3; ++k)
        diff = std::max(diff, std::abs(cpu.color.at<cv::Vec3b>(i, j)[k] - dev.color.at<cv::Vec3b>(i, j)[k]));
      if (diff <= kColorTol) continue;
      bool uniform = true;
      for (int di = -1; di <= 1; ++di)
        for (int dj = -1; dj <= 1; ++dj) {
          const int y = std::clamp(i + di, 0, L.rows - 1), x = std::clamp(j + dj, 0, L.cols - 1);
          uniform = uniform && L.at<int>(y, x) == L.at<int>(i, j);
        }
      (uniform ? bad_interior : bad_boundary)++;
    }
  EXPECT_EQ(bad_interior, 0) << sc.describe();
  EXPECT_LE(bad_boundary, 2 + kLabelBudget * c.covered) << sc.describe();
}

// --- the device path against the C++ reference ------------------------------

TEST(RenderCpuVsDevice, RandomScenes) {
  std::mt19937 rng(test::test_seed() + 101);
  const bool have_link = !test::shared_dir().empty();
  for (int trial = 0; trial < 6; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    Scene sc = random_scene(rng, have_link && trial % 2 == 0);
    Renderer cpu(sc.camera, sc.meshes, "cpu", sc.supersample);
    Renderer dev(sc.camera, sc.meshes, "", sc.supersample);
    EXPECT_EQ(cpu.device_name(), "cpu");
    EXPECT_NE(dev.device_name(), "cpu");
    const cv::Mat bg = trial % 3 == 0 ? cv::Mat() : sc.background;
    const RenderOutput a = cpu.render(sc.poses, sc.materials, sc.light, bg);
    const RenderOutput b = dev.render(sc.poses, sc.materials, sc.light, bg);
    ASSERT_EQ(a.color.type(), CV_8UC3);
    ASSERT_EQ(b.color.size(), a.color.size());
    EXPECT_GT(cv::countNonZero(a.label >= 0), 0) << "the scene shows nothing: " << sc.describe();
    expect_same_render(sc, a, b, true);
    const RenderOutput c = cpu.render_depth_labels(sc.poses);
    const RenderOutput d = dev.render_depth_labels(sc.poses);
    EXPECT_TRUE(c.color.empty() && d.color.empty());
    expect_same_render(sc, c, d, false);
    // render() reads depth and labels at the same pixel centres.
    EXPECT_EQ(cv::countNonZero(a.label != c.label), 0);
  }
}

TEST(RenderCpuVsDevice, SampleArm) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "../shared is absent";
  const std::string dir = test::shared_dir() + "/data/sample-snake8/arm/meshes/";
  Scene sc;
  sc.camera = make_camera(280, 280, 0, 319.5, 239.5, 640, 480);
  std::mt19937 rng(test::test_seed() + 202);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int l = 0; l < 8; ++l) {
    sc.meshes.push_back(std::make_shared<Mesh>(Mesh::load(dir + "link" + std::to_string(l) + ".stl")));
    // A chain across the image, each link turned a little.
    sc.poses.push_back(pose_at({-0.25 + 0.07 * l, 0.03 * u(rng), 0.35 + 0.02 * l},
                               Eigen::Vector3d(1.4, 0.3 * u(rng), 0.3 * u(rng))));
    sc.materials.push_back(Material{});
  }
  Renderer cpu(sc.camera, sc.meshes, "cpu");
  Renderer dev(sc.camera, sc.meshes);
  const RenderOutput a = cpu.render(sc.poses, sc.materials, sc.light);
  const RenderOutput b = dev.render(sc.poses, sc.materials, sc.light);
  EXPECT_GT(cv::countNonZero(a.label >= 0), 5000);
  expect_same_render(sc, a, b, true);
}

// Triangles of a million samples (more loop iterations than lavapipe lets one
// invocation run), and a frame needing more bands than the last: the list
// grows and the frame runs again, with the same result as the reference.
TEST(RenderCpuVsDevice, HugeTrianglesAndGrowingLists) {
  const Camera cam = make_camera(350, 350, 0.5, 199.5, 149.5, 400, 300);
  const std::vector<MeshPtr> meshes = {square_mesh(1.f), cube_mesh(0.2f, Eigen::Vector3f::Constant(-0.1f))};
  const std::vector<Material> mats(2);
  cv::Mat bg(300, 400, CV_8UC3, cv::Scalar(200, 100, 50));
  Renderer cpu(cam, meshes, "cpu", 3), dev(cam, meshes, "", 3);
  Scene sc;
  sc.camera = cam;
  sc.meshes = meshes;
  for (double z : {30.0, 0.6, 0.3}) {  // far and small, then filling the view
    SCOPED_TRACE("square at " + std::to_string(z) + " m");
    sc.poses = {pose_at({0.05, -0.03, z}, Eigen::Vector3d(0.2, 0.1, 0)),
                pose_at({0.02, 0.01, 0.5 * z}, Eigen::Vector3d(0.5, 0.7, 0.1))};
    const RenderOutput a = cpu.render(sc.poses, mats, Light{}, bg);
    const RenderOutput b = dev.render(sc.poses, mats, Light{}, bg);
    expect_same_render(sc, a, b, true);
    if (z < 1) EXPECT_EQ(cv::countNonZero(a.label >= 0), 400 * 300);
  }
}

// --- geometry against double-precision references ---------------------------

// A cube seen squarely, its front face straddling the optical axis: the
// silhouette is the front face exactly, with edges 0.1 px from pixel centres.
TEST(RenderGeometry, PixelCentreAndSupersampleConventions) {
  const Camera cam = make_camera(100, 100, 0, 60.1, 50.9, 120, 100);
  const std::vector<MeshPtr> meshes = {cube_mesh(0.5f, {-0.3f, -0.2f, 0.f})};
  const std::vector<Pose> poses = {pose_at({0, 0, 1.0})};
  // Front face z = 1: u in [30.1, 80.1], v in [30.9, 80.9]: pixels 31..80 both ways.
  Material white;
  white.albedo = Eigen::Vector3f::Ones();
  white.specular = 0;
  Light flat;
  flat.color = Eigen::Vector3f::Zero();
  flat.ambient = 1;  // colour = 1 wherever covered
  for (const std::string device : {"cpu", ""}) {
    SCOPED_TRACE("device '" + device + "'");
    Renderer r(cam, meshes, device, 2);
    const RenderOutput o = r.render(poses, {white}, flat);
    int wrong = 0;
    for (int i = 0; i < 100; ++i)
      for (int j = 0; j < 120; ++j) {
        const bool in = i >= 31 && i <= 80 && j >= 31 && j <= 80;
        wrong += (o.label.at<int>(i, j) == 0) != in;
        if (in) EXPECT_NEAR(o.depth.at<float>(i, j), 1.0f, 1e-6f) << i << ", " << j;
        if (!in) EXPECT_TRUE(std::isinf(o.depth.at<float>(i, j)));
      }
    EXPECT_EQ(wrong, 0);
    // Samples at +-0.25 px: the columns and rows just outside are half covered.
    EXPECT_EQ(o.color.at<cv::Vec3b>(50, 50), cv::Vec3b(255, 255, 255));
    EXPECT_EQ(o.color.at<cv::Vec3b>(50, 30)[1], 128);  // 30.25 in, 29.75 out
    EXPECT_EQ(o.color.at<cv::Vec3b>(50, 80)[1], 128);  // 79.75 in, 80.25 out
    EXPECT_EQ(o.color.at<cv::Vec3b>(30, 50)[1], 0);    // 29.75, 30.25 < 30.9
    EXPECT_EQ(o.color.at<cv::Vec3b>(31, 50)[1], 128);  // 31.25 in, 30.75 out
    EXPECT_EQ(o.color.at<cv::Vec3b>(31, 30)[1], 64);   // one sample of four
    EXPECT_EQ(o.color.at<cv::Vec3b>(80, 50)[1], 255);
    EXPECT_EQ(o.color.at<cv::Vec3b>(81, 50)[1], 128);  // 80.75 < 80.9 < 81.25
    EXPECT_EQ(o.color.at<cv::Vec3b>(82, 50)[1], 0);
  }
}

// Edges exactly on pixel centres: the top-left rule gives a centre on a left
// or top edge to the triangle, one on a right or bottom edge to its
// neighbour, so a shared edge is drawn once: not twice, no gap.
TEST(RenderGeometry, TopLeftFillRule) {
  // u = 100 x + 55, v = 100 y + 55 at z = 1: vertices land exactly on pixel
  // centres. With s = 2 (samples at +-0.25 px) the outline pixels are half covered.
  const Camera cam = make_camera(100, 100, 0, 55, 55, 110, 110);
  auto rect = [](float x0, float y0, float x1, float y1) {  // two triangles, diagonal through (x0,y0)-(x1,y1)
    std::vector<Eigen::Vector3f> c = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
    return std::make_shared<Mesh>(Mesh::from_triangles(c, "rect"));
  };
  const auto whole = rect(-0.25f, -0.25f, 0.25f, 0.25f);  // pixels 30..80, diagonal on centres (k, k)
  const auto left = rect(-0.25f, -0.25f, 0.f, 0.25f), right = rect(0.f, -0.25f, 0.25f, 0.25f);
  const auto top = rect(-0.25f, -0.25f, 0.25f, 0.f), bottom = rect(-0.25f, 0.f, 0.25f, 0.25f);
  const Pose at = pose_at({0, 0, 1});
  Material white;
  white.albedo = Eigen::Vector3f::Ones();
  white.specular = 0;
  Light flat;
  flat.color = Eigen::Vector3f::Zero();
  flat.ambient = 1;
  auto expected_color = [](int s, int i, int j) {
    auto cover = [s](int k) { return k > 30 && k < 80 ? 1.0 : (k == 30 || k == 80) && s == 2 ? 0.5 : k == 30 ? 1.0 : 0.0; };
    return static_cast<int>(std::floor(255 * cover(i) * cover(j) + 0.5));
  };
  for (const std::string device : {"cpu", ""}) {
    for (int s : {1, 2}) {
      SCOPED_TRACE("device '" + device + "', supersample " + std::to_string(s));
      Renderer one(cam, {whole}, device, s);
      const RenderOutput o = one.render({at}, {white}, flat);
      int wrong = 0, wrong_color = 0;
      for (int i = 0; i < 110; ++i)
        for (int j = 0; j < 110; ++j) {
          const bool in = i >= 30 && i < 80 && j >= 30 && j < 80;  // left/top owned, right/bottom not
          wrong += (o.label.at<int>(i, j) == 0) != in;
          wrong_color += o.color.at<cv::Vec3b>(i, j)[0] != expected_color(s, i, j);
        }
      EXPECT_EQ(wrong, 0);
      EXPECT_EQ(wrong_color, 0);
      // Side by side and coplanar: the shared column (row) goes to the right (bottom) mesh.
      Renderer lr(cam, {left, right}, device, s), tb(cam, {top, bottom}, device, s);
      const RenderOutput a = lr.render({at, at}, {white, white}, flat), b = tb.render({at, at}, {white, white}, flat);
      int wrong_lr = 0, wrong_tb = 0;
      for (int i = 0; i < 110; ++i)
        for (int j = 0; j < 110; ++j) {
          const bool in = i >= 30 && i < 80 && j >= 30 && j < 80;
          wrong_lr += a.label.at<int>(i, j) != (in ? (j >= 55 ? 1 : 0) : -1);
          wrong_tb += b.label.at<int>(i, j) != (in ? (i >= 55 ? 1 : 0) : -1);
          wrong_color += a.color.at<cv::Vec3b>(i, j)[0] != expected_color(s, i, j);
        }
      EXPECT_EQ(wrong_lr, 0);
      EXPECT_EQ(wrong_tb, 0);
      EXPECT_EQ(wrong_color, 0);
    }
  }
}

// Silhouette of a cube in random poses against the convex hull of its
// projected corners: only pixels whose centre is within a hair of the outline
// may differ, and the hull's vertices sit on the label mask's corners.
TEST(RenderGeometry, CubeSilhouetteIsHullOfProjectedCorners) {
  std::mt19937 rng(test::test_seed() + 303);
  std::uniform_real_distribution<double> u(-1, 1);
  const Camera cam = make_camera(230, 220, 1.5, 101.3, 79.6, 200, 160);
  const auto cube = cube_mesh(0.3f, Eigen::Vector3f::Constant(-0.15f));
  Renderer cpu(cam, {cube}, "cpu", 1), dev(cam, {cube}, "", 1);
  for (int trial = 0; trial < 4; ++trial) {
    const Pose T = pose_at({0.1 * u(rng), 0.1 * u(rng), 1.0 + 0.3 * u(rng)}, Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3);
    std::vector<Eigen::Vector2d> corners;
    for (const auto& v : cube->vertices()) corners.push_back(project(cam, T * v.cast<double>()));
    const std::vector<Eigen::Vector2d> hull = convex_hull(corners);
    for (Renderer* r : {&cpu, &dev}) {
      SCOPED_TRACE(r->device_name() + ", trial " + std::to_string(trial));
      const RenderOutput o = r->render_depth_labels({T});
      int mismatched = 0, far_off = 0;
      for (int i = 0; i < cam.height(); ++i)
        for (int j = 0; j < cam.width(); ++j) {
          const Eigen::Vector2d p(j, i);
          if ((o.label.at<int>(i, j) == 0) == in_convex(hull, p)) continue;
          ++mismatched;
          far_off += polygon_distance(hull, p) > kEdgeTolPx;
        }
      EXPECT_EQ(far_off, 0);
      EXPECT_LE(mismatched, 4);
      // Each hull vertex is a corner of the mask: some covered pixel centre lies
      // as near to it as the corner's angle allows (a disc of radius 1/sqrt(2)
      // always holds a pixel centre; the widest one in a wedge of angle a sits
      // r / sin(a/2) from its apex).
      for (size_t k = 0; k < hull.size(); ++k) {
        const Eigen::Vector2d& c = hull[k];
        if (c.x() < 3 || c.y() < 3 || c.x() > cam.width() - 4 || c.y() > cam.height() - 4) continue;
        const Eigen::Vector2d e1 = (hull[(k + 1) % hull.size()] - c).normalized();
        const Eigen::Vector2d e2 = (hull[(k + hull.size() - 1) % hull.size()] - c).normalized();
        const double angle = std::acos(std::clamp(e1.dot(e2), -1.0, 1.0));
        const double r = std::sqrt(0.5), bound = r + r / std::sin(0.5 * angle) + kEdgeTolPx;
        double best = 1e9;
        for (int i = 0; i < cam.height(); ++i)
          for (int j = 0; j < cam.width(); ++j)
            if (o.label.at<int>(i, j) == 0) best = std::min(best, (Eigen::Vector2d(j, i) - c).norm());
        EXPECT_LE(best, bound) << "hull corner at " << c.transpose() << ", angle " << angle;
      }
    }
  }
}

// A non-convex mesh: the union of its projected triangles, drawn here with
// pixel-centre coverage in double precision.
TEST(RenderGeometry, SampleLinkSilhouette) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "../shared is absent";
  const auto link = std::make_shared<Mesh>(Mesh::load(test::shared_dir() + "/data/sample-snake8/arm/meshes/link0.stl"));
  const Camera cam = make_camera(400, 400, 0, 79.5, 79.5, 160, 160);
  std::mt19937 rng(test::test_seed() + 404);
  std::uniform_real_distribution<double> u(-1, 1);
  const Pose T = pose_at({0.005 * u(rng), 0.005 * u(rng), 0.35}, Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3);
  const auto tris = projected(cam, *link, T);
  for (const std::string device : {"cpu", ""}) {
    Renderer r(cam, {link}, device, 1);
    const RenderOutput o = r.render_depth_labels({T});
    int mismatched = 0, far_off = 0, covered = 0;
    for (int i = 0; i < cam.height(); ++i)
      for (int j = 0; j < cam.width(); ++j) {
        const Eigen::Vector2d p(j, i);
        bool in = false;
        for (const auto& t : tris) in = in || in_triangle(t, p);
        covered += in;
        if ((o.label.at<int>(i, j) == 0) == in) continue;
        ++mismatched;
        far_off += edge_distance(tris, p) > kEdgeTolPx;
      }
    EXPECT_GT(covered, 800) << "the link should fill much of the image";
    EXPECT_EQ(far_off, 0) << r.device_name();
    EXPECT_LE(mismatched, 4) << r.device_name();
  }
}

// Depth is perspective-correct: on a tilted plane it equals the ray's hit.
TEST(RenderGeometry, DepthOfPlanes) {
  const Camera cam = make_camera(150, 160, 0.7, 63.2, 47.9, 128, 96);
  const auto square = square_mesh(4.f);
  const Pose facing = pose_at({0.1, -0.05, 1.7});
  const Pose tilted = pose_at({0.0, 0.0, 1.5}, Eigen::Vector3d(0.5, 0.4, 0.2));
  const Eigen::Vector3d n = tilted.linear().col(2), o = tilted.translation();
  for (const std::string device : {"cpu", ""}) {
    Renderer r(cam, {square}, device);
    RenderOutput f = r.render_depth_labels({facing});
    EXPECT_EQ(cv::countNonZero(f.label == 0), 128 * 96);
    double max_err = 0;
    for (int i = 0; i < 96; ++i)
      for (int j = 0; j < 128; ++j) max_err = std::max(max_err, std::abs(f.depth.at<float>(i, j) - 1.7) / 1.7);
    EXPECT_LT(max_err, 1e-6) << device;
    RenderOutput t = r.render_depth_labels({tilted});
    max_err = 0;
    int compared = 0;
    for (int i = 0; i < 96; ++i)
      for (int j = 0; j < 128; ++j) {
        const double yn = (i - 47.9) / 160.0, xn = (j - 63.2 - 0.7 * yn) / 150.0;
        const double z = n.dot(o) / n.dot(Eigen::Vector3d(xn, yn, 1));
        const Eigen::Vector3d in_plane = tilted.inverse() * (z * Eigen::Vector3d(xn, yn, 1));
        if (in_plane.head<2>().cwiseAbs().maxCoeff() > 3.9) continue;  // off the square
        ++compared;
        ASSERT_EQ(t.label.at<int>(i, j), 0) << i << ", " << j;
        max_err = std::max(max_err, std::abs(t.depth.at<float>(i, j) - z) / z);
      }
    EXPECT_GT(compared, 128 * 96 / 2);
    EXPECT_LT(max_err, 1e-5) << device;
  }
}

// A floor that runs from behind the camera to 4 m: clipped at the near plane,
// it covers exactly the pixels whose rays hit it in front.
TEST(RenderGeometry, NearPlaneClipping) {
  const Camera cam = make_camera(100, 100, 0, 63.5, 47.5, 128, 96);
  const auto square = square_mesh(2.f);
  // The square turned to the plane y = 0.3, spanning x in [-2, 2], z in [-0.5, 3.5] (partly behind the camera).
  const Pose floor = pose_at({0, 0.3, 1.5}, Eigen::Vector3d(M_PI / 2, 0, 0));
  std::vector<Renderer> renderers;
  renderers.emplace_back(cam, std::vector<MeshPtr>{square}, "cpu", 2);
  renderers.emplace_back(cam, std::vector<MeshPtr>{square}, "", 2);
  std::vector<RenderOutput> outs;
  for (Renderer& r : renderers) {
    SCOPED_TRACE(r.device_name());
    outs.push_back(r.render({floor}, {Material{}}, Light{}));
    const RenderOutput& o = outs.back();
    int wrong = 0;
    for (int i = 0; i < 96; ++i)
      for (int j = 0; j < 128; ++j) {
        const double yn = (i - 47.5) / 100.0, xn = (j - 63.5) / 100.0;
        const double z = yn > 0 ? 0.3 / yn : std::numeric_limits<double>::infinity();
        const double x = xn * z;
        const bool in = z <= 3.5 && std::abs(x) <= 2;
        const bool near_edge = std::abs(z - 3.5) < 0.2 || std::abs(std::abs(x) - 2) < 0.05;
        if (near_edge) continue;
        wrong += (o.label.at<int>(i, j) == 0) != in;
        if (in) EXPECT_NEAR(o.depth.at<float>(i, j), z, kDepthRelTol * z) << i << ", " << j;
      }
    EXPECT_EQ(wrong, 0);
    double min_depth = 1e9;
    cv::minMaxLoc(o.depth, &min_depth);
    EXPECT_GE(min_depth, 0.01);
  }
  // The clipped pieces are not the projected triangles, so the edge test of
  // the other comparisons does not apply: a plain budget.
  EXPECT_LE(cv::countNonZero(outs[0].label != outs[1].label), 2 + kLabelBudget * cv::countNonZero(outs[0].label >= 0));
  double max_diff = 0;
  cv::minMaxLoc(cv::abs(outs[0].color - outs[1].color), nullptr, &max_diff);
  EXPECT_LE(max_diff, kColorTol);
  // A mesh wholly behind the near plane draws nothing.
  RenderOutput behind = renderers[1].render_depth_labels({pose_at({0, 0, 0.005})});
  EXPECT_EQ(cv::countNonZero(behind.label >= 0), 0);
}

TEST(RenderGeometry, NearerMeshHidesFartherWhateverTheOrder) {
  const Camera cam = make_camera(200, 200, 0, 79.5, 59.5, 160, 120);
  const auto big = square_mesh(0.3f), small = square_mesh(0.1f);
  for (const std::string device : {"cpu", ""}) {
    // small in front of big, listed after it and then before it
    Renderer r(cam, {big, small}, device);
    RenderOutput o = r.render_depth_labels({pose_at({0, 0, 1.0}), pose_at({0.02, 0, 0.8})});
    EXPECT_EQ(o.label.at<int>(60, 85), 1);
    EXPECT_NEAR(o.depth.at<float>(60, 85), 0.8f, 1e-6f);
    EXPECT_EQ(o.label.at<int>(60, 20), 0);
    Renderer q(cam, {small, big}, device);
    RenderOutput p = q.render_depth_labels({pose_at({0.02, 0, 0.8}), pose_at({0, 0, 1.0})});
    EXPECT_EQ(p.label.at<int>(60, 85), 0);
    EXPECT_EQ(p.label.at<int>(60, 20), 1);
    EXPECT_EQ(cv::countNonZero((o.label == 1) != (p.label == 0)), 0) << device;
    // Coplanar: equal depth goes to the lower mesh index.
    RenderOutput tie = r.render_depth_labels({pose_at({0, 0, 1.0}), pose_at({0, 0, 1.0})});
    EXPECT_EQ(cv::countNonZero(tie.label == 1), 0) << device;
  }
}

// The documented shading formula, checked at one pixel; back faces are lit
// with the normal flipped; uncovered pixels keep the background.
TEST(RenderShading, BlinnPhongFormulaBackFacesAndBackground) {
  const Camera cam = make_camera(100, 100, 0, 31.5, 31.5, 64, 64);
  const auto square = square_mesh(0.2f);
  Material m;
  m.albedo = {0.8f, 0.5f, 0.2f};
  m.specular = 0.4f;
  m.shininess = 8.f;
  Light light;
  light.position_cam = {0.3f, -0.2f, 0.1f};
  light.color = {1.f, 0.9f, 0.8f};
  light.ambient = 0.2f;
  const Pose T = pose_at({0, 0, 1}, Eigen::Vector3d(0.3, -0.2, 0));
  const Pose back = T * pose_at({0, 0, 0}, Eigen::Vector3d(M_PI, 0, 0));  // the same plane, normal away
  cv::Mat bg(64, 64, CV_8UC3, cv::Scalar(10, 20, 30));
  for (const std::string device : {"cpu", ""}) {
    Renderer r(cam, {square}, device, 1);
    const RenderOutput o = r.render({T}, {m}, light, bg);
    const RenderOutput b = r.render({back}, {m}, light, bg);
    // Expected at pixel (31, 40), in double.
    const int i = 31, j = 40;
    Eigen::Vector3d n = T.linear().col(2);
    const Eigen::Vector3d o_ = T.translation();
    const Eigen::Vector3d ray((j - 31.5) / 100.0, (i - 31.5) / 100.0, 1.0);
    const Eigen::Vector3d p = ray * (n.dot(o_) / n.dot(ray));
    const Eigen::Vector3d V = -p.normalized();
    if (n.dot(V) < 0) n = -n;
    const Eigen::Vector3d L = (light.position_cam.cast<double>() - p).normalized(), H = (L + V).normalized();
    const double ndl = std::max(n.dot(L), 0.0);
    const double spec = ndl > 0 ? std::pow(std::max(n.dot(H), 0.0), 8.0) : 0.0;
    for (int k = 0; k < 3; ++k) {
      const double c = m.albedo[k] * 0.2 + light.color[k] * (m.albedo[k] * ndl + 0.4 * spec);
      const int want = static_cast<int>(std::floor(std::clamp(c, 0.0, 1.0) * 255 + 0.5));
      EXPECT_NEAR(o.color.at<cv::Vec3b>(i, j)[2 - k], want, 1) << device << " channel " << k;  // BGR
      EXPECT_NEAR(b.color.at<cv::Vec3b>(i, j)[2 - k], want, 1) << device << " back face, channel " << k;
    }
    EXPECT_EQ(b.label.at<int>(i, j), 0);
    EXPECT_EQ(o.color.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30)) << "background kept where uncovered";
    EXPECT_EQ(o.label.at<int>(0, 0), -1);
    const RenderOutput black = r.render({T}, {m}, light);
    EXPECT_EQ(black.color.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  }
}

TEST(RenderDevice, DeterministicAndReusable) {
  std::mt19937 rng(test::test_seed() + 505);
  Scene sc = random_scene(rng, false);
  Renderer dev(sc.camera, sc.meshes, "", sc.supersample);
  const RenderOutput a = dev.render(sc.poses, sc.materials, sc.light, sc.background);
  dev.render_depth_labels(sc.poses);  // something else in between
  const RenderOutput b = dev.render(sc.poses, sc.materials, sc.light, sc.background);
  EXPECT_EQ(cv::countNonZero(a.color.reshape(1) != b.color.reshape(1)), 0);
  EXPECT_EQ(cv::countNonZero(a.label != b.label), 0);
  EXPECT_EQ(std::memcmp(a.depth.data, b.depth.data, a.depth.total() * sizeof(float)), 0);
  // Moving a mesh away and back gives the same image again (no state kept).
  std::vector<Pose> moved = sc.poses;
  moved[0].translation().z() += 5;
  dev.render(moved, sc.materials, sc.light);
  const RenderOutput c = dev.render(sc.poses, sc.materials, sc.light, sc.background);
  EXPECT_EQ(cv::countNonZero(a.color.reshape(1) != c.color.reshape(1)), 0);
  // No meshes at all is fine too.
  Renderer empty(sc.camera, {}, "", 2);
  const RenderOutput e = empty.render({}, {}, Light{});
  EXPECT_EQ(cv::countNonZero(e.label >= 0), 0);
  EXPECT_EQ(cv::countNonZero(e.color.reshape(1)), 0);
}

// The C++ renderer reuses its output buffers once nobody holds them: an
// image the caller kept must not change under the next render.
TEST(RenderDevice, AKeptImageIsNotOverwritten) {
  std::mt19937 rng(test::test_seed() + 506);
  Scene sc = random_scene(rng, false);
  std::vector<Pose> moved = sc.poses;
  for (Pose& p : moved) p.translation().x() += 0.05;
  for (const std::string device : {"cpu", ""}) {
    SCOPED_TRACE(device.empty() ? "vulkan" : device);
    Renderer r(sc.camera, sc.meshes, device, 1);
    const RenderOutput kept = r.render_depth_labels(sc.poses);
    const cv::Mat depth = kept.depth.clone(), label = kept.label.clone();
    const RenderOutput other = r.render_depth_labels(moved);
    ASSERT_GT(cv::countNonZero(other.label != label), 0) << "the moved arm should render differently";
    EXPECT_EQ(cv::countNonZero(kept.label != label), 0);
    EXPECT_EQ(std::memcmp(kept.depth.data, depth.data, depth.total() * sizeof(float)), 0);
    {
      const RenderOutput dropped = r.render_depth_labels(moved);  // released at once: its buffers are reused
    }
    const RenderOutput again = r.render_depth_labels(sc.poses);
    EXPECT_EQ(cv::countNonZero(again.label != label), 0);
  }
}

TEST(RenderErrors, BadInputsNameTheProblem) {
  const Camera cam = make_camera(100, 100, 0, 31.5, 23.5, 64, 48);
  const auto cube = cube_mesh(0.2f);
  for (const std::string device : {"cpu", ""}) {
    Renderer r(cam, {cube, cube}, device);
    const Pose T = pose_at({0, 0, 1});
    EXPECT_THROW_MSG(r.render_depth_labels({T}), FormatError, "T_cam_mesh: expected 2 poses (one per mesh), got 1");
    EXPECT_THROW_MSG(r.render({T, T}, {Material{}}, Light{}), FormatError, "materials: expected 2 materials");
    EXPECT_THROW_MSG(r.render({T, T}, {Material{}, Material{}}, Light{}, cv::Mat(48, 63, CV_8UC3)), FormatError,
                     "background: expected an empty image or a CV_8UC3 BGR image of 64x48, got CV_8UC3 63x48");
    EXPECT_THROW_MSG(r.render({T, T}, {Material{}, Material{}}, Light{}, cv::Mat(48, 64, CV_8UC1)), FormatError,
                     "got CV_8UC1 64x48");
    Pose nan = T;
    nan.translation().x() = std::nan("");
    EXPECT_THROW_MSG(r.render_depth_labels({T, nan}), FormatError, "T_cam_mesh[1] has a non-finite entry");
    Material bad;
    bad.shininess = -1;
    EXPECT_THROW_MSG(r.render({T, T}, {Material{}, bad}, Light{}), FormatError, "materials[1].shininess");
    Light dark;
    dark.ambient = std::nanf("");
    EXPECT_THROW_MSG(r.render({T, T}, {Material{}, Material{}}, dark), FormatError, "light.ambient");
  }
  EXPECT_THROW_MSG(Renderer(cam, {cube}, "cpu", 0), FormatError, "supersample: expected 1..8, got 0");
  EXPECT_THROW_MSG(Renderer(cam, {cube, nullptr}, "cpu"), FormatError, "meshes[1] is null");
  EXPECT_THROW_MSG(Renderer(Camera(), {cube}, "cpu"), FormatError, "camera: expected a positive image size");
  EXPECT_NO_THROW(Renderer(cam, {cube}, "cpu", 8));
  EXPECT_THROW_MSG(Renderer(make_camera(100, 100, 0, 1000, 1000, 2100, 2000), {cube}, "cpu", 8), FormatError,
                   "more than 16384 samples per side");
  EXPECT_THROW_MSG(Renderer(cam, {cube}, "no-such-gpu"), DeviceError, "no-such-gpu");
}

// Timings at 640x480 with the sample arm over its frames (checked against
// the reference first); run with
//   linktrack_tests --gtest_also_run_disabled_tests --gtest_filter='RenderBenchmark.*'
TEST(RenderBenchmark, DISABLED_SampleArm640x480) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "../shared is absent";
  const Sequence seq = Sequence::open(test::shared_dir() + "/data/sample-snake8");
  std::vector<MeshPtr> meshes;
  size_t triangles = 0;
  for (const Link& l : seq.arm().links()) meshes.push_back(l.mesh), triangles += l.mesh->triangles().size();
  std::vector<std::vector<Pose>> frames;
  for (int f = 0; f < seq.frames(); ++f) {
    std::vector<Pose> T;
    for (int l = 0; l < seq.arm().num_links(); ++l)
      T.push_back(seq.camera_poses()[f].inverse() * seq.ground_truth()[l][f]);
    frames.push_back(T);
  }
  const std::vector<Material> mats(meshes.size());
  const cv::Mat bg = seq.image(0);
  std::printf("[ bench    ] %zu meshes, %zu triangles, %dx%d, %zu frames\n", meshes.size(), triangles,
              seq.camera().width(), seq.camera().height(), frames.size());
  for (int s : {1, 2}) {
    Renderer cpu(seq.camera(), meshes, "cpu", s);
    for (const std::string device : {"cpu", ""}) {
      const auto t0 = std::chrono::steady_clock::now();
      Renderer r(seq.camera(), meshes, device, s);
      const double construct_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const RenderOutput o = r.render(frames[0], mats, Light{}, bg), ref = cpu.render(frames[0], mats, Light{}, bg);
      EXPECT_LE(cv::countNonZero(o.label != ref.label), 2 + kLabelBudget * cv::countNonZero(ref.label >= 0));
      auto time = [&](auto&& f) {
        std::vector<double> ms;
        for (size_t k = 0; k < frames.size(); ++k) {
          const auto a = std::chrono::steady_clock::now();
          f(frames[k]);
          ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
        }
        std::sort(ms.begin(), ms.end());
        return std::make_pair(ms[0], ms[ms.size() / 2]);
      };
      const auto [render_min, render_med] = time([&](const std::vector<Pose>& T) { r.render(T, mats, Light{}, bg); });
      const auto [dl_min, dl_med] = time([&](const std::vector<Pose>& T) { r.render_depth_labels(T); });
      std::printf("[ bench    ] %-32s s=%d  construct %5.1f ms  render min %5.1f median %5.1f ms  "
                  "render_depth_labels min %4.1f median %4.1f ms\n",
                  r.device_name().c_str(), s, construct_ms, render_min, render_med, dl_min, dl_med);
    }
  }
}

}  // namespace
}  // namespace linktrack
