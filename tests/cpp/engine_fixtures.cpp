#include "engine_fixtures.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace linktrack::test {

Mesh uv_sphere(float r, int rings, int sectors) {
  std::vector<Eigen::Vector3f> v;
  std::vector<std::array<int, 3>> f;
  v.push_back({0, 0, -r});
  for (int i = 1; i < rings; ++i) {
    float th = static_cast<float>(M_PI) * i / rings;
    for (int j = 0; j < sectors; ++j) {
      float ph = 2.f * static_cast<float>(M_PI) * j / sectors;
      v.push_back({r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), -r * std::cos(th)});
    }
  }
  v.push_back({0, 0, r});
  auto idx = [&](int ring, int j) { return 1 + (ring - 1) * sectors + (j % sectors); };
  for (int j = 0; j < sectors; ++j) f.push_back({0, idx(1, j + 1), idx(1, j)});
  for (int i = 1; i < rings - 1; ++i)
    for (int j = 0; j < sectors; ++j) {
      f.push_back({idx(i, j), idx(i, j + 1), idx(i + 1, j + 1)});
      f.push_back({idx(i, j), idx(i + 1, j + 1), idx(i + 1, j)});
    }
  const int top = static_cast<int>(v.size()) - 1;
  for (int j = 0; j < sectors; ++j) f.push_back({top, idx(rings - 1, j), idx(rings - 1, j + 1)});
  return Mesh::from_indexed(v, f, "uv_sphere");
}

Mesh cylinder(float r, float len, int sides) {
  std::vector<Eigen::Vector3f> v;
  std::vector<std::array<int, 3>> f;
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < sides; ++j) {
      float ph = 2.f * static_cast<float>(M_PI) * j / sides;
      v.push_back({r * std::cos(ph), r * std::sin(ph), (k ? 0.5f : -0.5f) * len});
    }
  v.push_back({0, 0, -0.5f * len});
  v.push_back({0, 0, 0.5f * len});
  const int cb = 2 * sides, ct = 2 * sides + 1;
  for (int j = 0; j < sides; ++j) {
    int a = j, b = (j + 1) % sides, c = sides + j, d = sides + (j + 1) % sides;
    f.push_back({a, b, d});
    f.push_back({a, d, c});
    f.push_back({cb, b, a});
    f.push_back({ct, c, d});
  }
  return Mesh::from_indexed(v, f, "cylinder");
}

namespace {
Mesh box(float sx, float sy, float sz) {
  std::vector<Eigen::Vector3f> v;
  for (int i = 0; i < 8; ++i) v.push_back({(i & 1 ? 0.5f : -0.5f) * sx, (i & 2 ? 0.5f : -0.5f) * sy, (i & 4 ? 0.5f : -0.5f) * sz});
  std::vector<std::array<int, 3>> f = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                       {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return Mesh::from_indexed(v, f, "box");
}
}  // namespace

Mesh random_mesh(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const int kind = std::uniform_int_distribution<int>(0, 2)(rng);
  if (kind == 0) {
    Mesh m = uv_sphere(0.025f + 0.02f * u(rng), 8 + static_cast<int>(10 * u(rng)), 10 + static_cast<int>(14 * u(rng)));
    // Jitter and stretch: creases appear where the jitter bends faces.
    std::vector<Eigen::Vector3f> v = m.vertices();
    Eigen::Vector3f stretch(1.f + u(rng), 1.f, 0.7f + u(rng));
    for (auto& p : v) p = p.cwiseProduct(stretch) * (1.f + 0.08f * (u(rng) - 0.5f));
    std::vector<std::array<int, 3>> f;
    for (const auto& t : m.triangles()) f.push_back(t.v);
    return Mesh::from_indexed(v, f, "jittered sphere");
  }
  if (kind == 1) return box(0.03f + 0.06f * u(rng), 0.03f + 0.05f * u(rng), 0.03f + 0.07f * u(rng));
  return cylinder(0.012f + 0.02f * u(rng), 0.05f + 0.06f * u(rng), 6 + static_cast<int>(26 * u(rng)));
}

Arm random_arm(std::mt19937& rng, int n) {
  std::vector<Link> links;
  std::vector<Joint> joints;
  for (int i = 0; i < n; ++i) {
    Link l;
    l.name = "r" + std::to_string(i);
    l.mesh = std::make_shared<const Mesh>(random_mesh(rng));
    l.proximal = Eigen::Vector3d(0, 0, -0.04);
    l.distal = Eigen::Vector3d(0, 0, 0.04);
    links.push_back(l);
    if (i) joints.push_back({i - 1, i, 45.0});
  }
  return Arm::from_parts("random", std::move(links), std::move(joints), 0, Eigen::Vector3d::Zero(), "random arm");
}

Arm cylinder_chain(int n, float length_m, double max_bend_deg) {
  auto mesh = std::make_shared<const Mesh>(cylinder(0.012f, length_m, 8));
  std::vector<Link> links;
  std::vector<Joint> joints;
  for (int i = 0; i < n; ++i) {
    Link l;
    l.name = "p" + std::to_string(i);
    l.mesh = mesh;
    l.proximal = Eigen::Vector3d(0, 0, -0.5 * length_m);
    l.distal = Eigen::Vector3d(0, 0, 0.5 * length_m);
    links.push_back(l);
    if (i) joints.push_back({i - 1, i, max_bend_deg});
  }
  return Arm::from_parts("cylinders", std::move(links), std::move(joints), 0, Eigen::Vector3d::Zero(), "cylinder chain");
}

Pose random_pose_in_view(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose T = Pose::Identity();
  Eigen::Vector3d axis(u(rng), u(rng), u(rng));
  T.linear() = Eigen::AngleAxisd(M_PI * u(rng), axis.normalized()).toRotationMatrix();
  const double z = 0.25 + 0.35 * (0.5 + 0.5 * u(rng));
  T.translation() = Eigen::Vector3d(0.25 * z * u(rng), 0.2 * z * u(rng), z);
  return T;
}

Pose perturb(std::mt19937& rng, const Pose& T, double deg, double mm) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose D = Pose::Identity();
  D.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized())
                   .toRotationMatrix();
  D.translation() = 1e-3 * mm * Eigen::Vector3d(u(rng), u(rng), u(rng));
  Pose out = T;
  out.linear() = D.linear() * T.linear();
  out.translation() += D.translation();
  return out;
}

Camera test_camera(int w, int h, double f) {
  Eigen::Matrix3d K;
  K << f, 0, 0.5 * (w - 1), 0, f, 0.5 * (h - 1), 0, 0, 1;
  return Camera(K, {}, w, h);
}

cv::Mat distance_of_points(const std::vector<Eigen::Vector2f>& pts, int w, int h, std::mt19937& rng, int clutter) {
  cv::Mat edges(h, w, CV_8U, cv::Scalar(255));
  std::uniform_int_distribution<int> ux(0, w - 1), uy(0, h - 1);
  for (int i = 0; i < clutter; ++i) cv::line(edges, {ux(rng), uy(rng)}, {ux(rng), uy(rng)}, cv::Scalar(0), 1);
  for (const auto& p : pts) {
    int x = static_cast<int>(std::floor(p.x() + 0.5f)), y = static_cast<int>(std::floor(p.y() + 0.5f));
    if (x >= 0 && x < w && y >= 0 && y < h) edges.at<uint8_t>(y, x) = 0;
  }
  cv::Mat dist;
  cv::distanceTransform(edges, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return dist;
}

}  // namespace linktrack::test
