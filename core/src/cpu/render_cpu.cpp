// The renderer's C++ reference (device "cpu"): the computation of
// shaders/render_*.comp written out plainly, float operation for float
// operation in the same order (see render_internal.h). Differences kept on
// purpose, none of which changes a result: it tests every sample in a
// triangle's bounds (the shaders skip what float row bounds rule out, and
// share the work out through lists of bands and tiles), it keeps
// (depth, index) in one pass where the device needs two atomic passes, and
// it fills bands of rows on all cores (the least (depth, index) per sample
// does not depend on the order).
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "render_internal.h"

// The comparison with the device relies on unfused float arithmetic.
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

namespace linktrack::render_detail {

namespace {

struct Vec3 {
  float x, y, z;
};

struct Snapped {
  int32_t x, y;  // 1/256 sample
};

// A triangle as the rasteriser walks it (GpuRasterTriangle on the device).
struct RasterTriangle {
  Snapped v[3];
  bool owns[3];  // edge k (v[k] -> v[k+1]) owns the samples on it: top-left rule
  uint32_t id;
  int x0, y0, x1, y1;  // bounds in samples, inclusive
  float A, B, C;       // 1/z = A (x - cx) + B (y - cy) + C over the grid
  float w_min, w_max;  // 1/z range over the vertices
};

Vec3 to_camera(const PoseF& P, const Eigen::Vector3f& p) {
  const float* R = P.R;
  return {((R[0] * p.x() + R[1] * p.y()) + R[2] * p.z()) + P.t[0],
          ((R[3] * p.x() + R[4] * p.y()) + R[5] * p.z()) + P.t[1],
          ((R[6] * p.x() + R[7] * p.y()) + R[8] * p.z()) + P.t[2]};
}

Vec3 rotate(const PoseF& P, const Eigen::Vector3f& n) {
  const float* R = P.R;
  return {(R[0] * n.x() + R[1] * n.y()) + R[2] * n.z(), (R[3] * n.x() + R[4] * n.y()) + R[5] * n.z(),
          (R[6] * n.x() + R[7] * n.y()) + R[8] * n.z()};
}

// Where inside -> outside crosses z = near, interpolated from the inside end.
Vec3 near_point(const Vec3& in, const Vec3& out) {
  const float t = (kNearZ - in.z) * (1.f / (out.z - in.z));
  return {in.x + (out.x - in.x) * t, in.y + (out.y - in.y) * t, kNearZ};
}

// Near-plane clip into 0, 1 or 2 triangles (as render_setup.comp does it).
// With one vertex a inside (then b, c in order): the triangle a, X(a,b),
// X(a,c). With one vertex a outside: the quad b, c, X(c,a), X(b,a) as two
// triangles fanned from b.
int clip_near(const Vec3 p[3], Vec3 pieces[2][3]) {
  const bool in[3] = {p[0].z >= kNearZ, p[1].z >= kNearZ, p[2].z >= kNearZ};
  const int inside = in[0] + in[1] + in[2];
  if (inside == 3) {
    pieces[0][0] = p[0], pieces[0][1] = p[1], pieces[0][2] = p[2];
    return 1;
  }
  if (inside == 0) return 0;
  // The odd one out: the inside vertex of one, the outside vertex of two.
  int odd = 0;
  while ((inside == 1) != in[odd]) ++odd;
  const Vec3& a = p[odd];
  const Vec3& b = p[(odd + 1) % 3];
  const Vec3& c = p[(odd + 2) % 3];
  if (inside == 1) {
    pieces[0][0] = a, pieces[0][1] = near_point(a, b), pieces[0][2] = near_point(a, c);
    return 1;
  }
  const Vec3 ca = near_point(c, a), ba = near_point(b, a);
  pieces[0][0] = b, pieces[0][1] = c, pieces[0][2] = ca;
  pieces[1][0] = b, pieces[1][1] = ca, pieces[1][2] = ba;
  return 2;
}

bool project_snapped(const SampleGrid& g, const Vec3& p, Snapped& X, float& inv_z) {
  const float w = 1.f / p.z;
  const float u = (g.fx * p.x + g.skew * p.y) * w + g.cx;
  const float v = (g.fy * p.y) * w + g.cy;
  inv_z = w;
  X = {0, 0};
  if (!(std::abs(u) < kGuardBandSamples && std::abs(v) < kGuardBandSamples)) return false;
  X = {static_cast<int32_t>(std::nearbyint(u * static_cast<float>(kSubpixelScale))),
       static_cast<int32_t>(std::nearbyint(v * static_cast<float>(kSubpixelScale)))};
  return true;
}

// a*b - c*d exactly (every term fits in 31 bits).
int64_t cross(int32_t a, int32_t b, int32_t c, int32_t d) {
  return static_cast<int64_t>(a) * b - static_cast<int64_t>(c) * d;
}

bool top_left(int32_t dx, int32_t dy) { return dy < 0 || (dy == 0 && dx > 0); }

// The edge functions at a sample, minus 1 for an edge that does not own its
// samples: the sample is covered when all three are >= 0.
void edge_values(const RasterTriangle& r, int32_t px, int32_t py, int64_t e[3]) {
  for (int k = 0; k < 3; ++k) {
    const Snapped& a = r.v[k];
    const Snapped& b = r.v[(k + 1) % 3];
    e[k] = cross(b.x - a.x, py - a.y, b.y - a.y, px - a.x) - (r.owns[k] ? 0 : 1);
  }
}

// 1/z over the grid from the triangle's camera-frame plane n.p = d,
// n = (b - a) x (c - a): along a sample's ray z (xn, yn, 1), 1/z = n.(xn, yn, 1) / d.
void inverse_depth_plane(const SampleGrid& g, const Vec3& a, const Vec3& b, const Vec3& c, RasterTriangle& r) {
  const Vec3 e1{b.x - a.x, b.y - a.y, b.z - a.z}, e2{c.x - a.x, c.y - a.y, c.z - a.z};
  const float nx = e1.y * e2.z - e1.z * e2.y;
  const float ny = e1.z * e2.x - e1.x * e2.z;
  const float nz = e1.x * e2.y - e1.y * e2.x;
  const float d = (nx * a.x + ny * a.y) + nz * a.z;
  const float inv_d = d != 0.f ? 1.f / d : 0.f;
  const float inv_fx = 1.f / g.fx, inv_fy = 1.f / g.fy;
  r.A = (nx * inv_fx) * inv_d;
  r.B = ((ny - (nx * g.skew) * inv_fx) * inv_fy) * inv_d;
  r.C = nz * inv_d;
}

float depth_at(const SampleGrid& g, const RasterTriangle& r, int sx, int sy) {
  const float iz = (r.A * (static_cast<float>(sx) - g.cx) + r.B * (static_cast<float>(sy) - g.cy)) + r.C;
  return 1.f / std::min(std::max(iz, r.w_min), r.w_max);
}

// The snapped, oriented, bounded triangle a b c on grid g; false when it
// covers no sample centre for sure (outside, no area, beyond the guard band).
bool setup_piece(const SampleGrid& g, const Vec3& a, const Vec3& b, const Vec3& c, uint32_t id,
                 RasterTriangle& r) {
  Snapped X[3];
  float w[3];
  if (!project_snapped(g, a, X[0], w[0]) || !project_snapped(g, b, X[1], w[1]) ||
      !project_snapped(g, c, X[2], w[2]))
    return false;
  const int64_t area = cross(X[1].x - X[0].x, X[2].y - X[0].y, X[1].y - X[0].y, X[2].x - X[0].x);
  if (area == 0) return false;
  if (area < 0) {
    std::swap(X[1], X[2]);
    std::swap(w[1], w[2]);
  }
  // Samples whose centre can be inside: ceil(min) .. floor(max), within the grid.
  const int32_t lo_x = std::min({X[0].x, X[1].x, X[2].x}), hi_x = std::max({X[0].x, X[1].x, X[2].x});
  const int32_t lo_y = std::min({X[0].y, X[1].y, X[2].y}), hi_y = std::max({X[0].y, X[1].y, X[2].y});
  r.x0 = std::max((lo_x + kSubpixelScale - 1) >> kSubpixelBits, 0);
  r.y0 = std::max((lo_y + kSubpixelScale - 1) >> kSubpixelBits, 0);
  r.x1 = std::min(hi_x >> kSubpixelBits, g.width - 1);
  r.y1 = std::min(hi_y >> kSubpixelBits, g.height - 1);
  if (r.x0 > r.x1 || r.y0 > r.y1) return false;

  for (int k = 0; k < 3; ++k) {
    r.v[k] = X[k];
    const Snapped& n = X[(k + 1) % 3];
    r.owns[k] = top_left(n.x - X[k].x, n.y - X[k].y);
  }
  r.id = id;
  inverse_depth_plane(g, a, b, c, r);
  r.w_min = std::min(std::min(w[0], w[1]), w[2]);
  r.w_max = std::max(std::max(w[0], w[1]), w[2]);
  return true;
}

// The nearest surface per sample of one grid: depth (+inf: none) and triangle index.
struct SampleImage {
  int width = 0, height = 0;
  std::vector<float> depth;
  std::vector<uint32_t> id;
};

// Into `img` (its buffers are reused: fresh pages cost more than the fill).
const SampleImage& rasterise(const SceneGeometry& scene, const std::vector<PoseF>& poses, const SampleGrid& g,
                             SampleImage& img) {
  img.width = g.width;
  img.height = g.height;
  const size_t n = static_cast<size_t>(g.width) * g.height;
  img.depth.assign(n, std::numeric_limits<float>::infinity());
  img.id.assign(n, kNoTriangle);
  // Set up every piece once, then fill bands of rows in parallel: each
  // sample keeps the least (depth, triangle index), which does not depend
  // on the order the pieces reach it, so the bands give the serial result.
  std::vector<RasterTriangle> pieces;
  pieces.reserve(scene.triangles.size());
  for (uint32_t t = 0; t < scene.triangles.size(); ++t) {
    const PoseF& P = poses[scene.triangle_mesh[t]];
    Vec3 p[3], clipped[2][3];
    for (int k = 0; k < 3; ++k) p[k] = to_camera(P, scene.vertices[scene.triangles[t][k]]);
    const int n_pieces = clip_near(p, clipped);
    for (int piece = 0; piece < n_pieces; ++piece) {
      RasterTriangle r;
      if (setup_piece(g, clipped[piece][0], clipped[piece][1], clipped[piece][2], t, r)) pieces.push_back(r);
    }
  }
  constexpr int kBandRows = 16;
  cv::parallel_for_(cv::Range(0, (g.height + kBandRows - 1) / kBandRows), [&](const cv::Range& bands) {
    const int band_y0 = bands.start * kBandRows, band_y1 = std::min(g.height, bands.end * kBandRows) - 1;
    for (const RasterTriangle& r : pieces) {
      const int y0 = std::max(r.y0, band_y0), y1 = std::min(r.y1, band_y1);
      for (int y = y0; y <= y1; ++y)
        for (int x = r.x0; x <= r.x1; ++x) {
          int64_t e[3];
          edge_values(r, x << kSubpixelBits, y << kSubpixelBits, e);
          if (e[0] < 0 || e[1] < 0 || e[2] < 0) continue;
          const float z = depth_at(g, r, x, y);
          const size_t i = static_cast<size_t>(y) * g.width + x;
          if (z < img.depth[i] || (z == img.depth[i] && r.id < img.id[i])) {
            img.depth[i] = z;
            img.id[i] = r.id;
          }
        }
    }
  });
  return img;
}

Eigen::Vector3f shade(const SampleGrid& g, const Eigen::Vector3f& normal_cam, const Material& m,
                      const Light& light, float z, int sx, int sy) {
  const float yn = (static_cast<float>(sy) - g.cy) * (1.f / g.fy);
  const float xn = (static_cast<float>(sx) - g.cx - g.skew * yn) * (1.f / g.fx);
  const Eigen::Vector3f p(xn * z, yn * z, z);
  Eigen::Vector3f n = normal_cam;
  const Eigen::Vector3f V = (-p).normalized();
  if (n.dot(V) < 0.f) n = -n;
  const Eigen::Vector3f L = (light.position_cam - p).normalized();
  const float ndl = std::max(n.dot(L), 0.f);
  const Eigen::Vector3f h = L + V;
  const Eigen::Vector3f H = h.dot(h) > 0.f ? h.normalized() : n;
  const float spec = ndl > 0.f ? std::pow(std::max(n.dot(H), 0.f), m.shininess) : 0.f;
  const Eigen::Vector3f c =
      m.albedo * light.ambient + light.color.cwiseProduct(m.albedo * ndl + Eigen::Vector3f::Constant(m.specular * spec));
  return c.cwiseMax(0.f).cwiseMin(1.f);
}

uint8_t to_byte(float c) {
  return static_cast<uint8_t>(std::floor(std::min(std::max(c, 0.f), 1.f) * 255.f + 0.5f));
}

class CpuBackend final : public Backend {
 public:
  CpuBackend(const Camera& camera, SceneGeometry scene, int s)
      : scene_(std::move(scene)), s_(s), width_(camera.width()), height_(camera.height()),
        centres_(sample_grid(camera, 1)), samples_(sample_grid(camera, s)) {}

  const std::string& name() const override { return name_; }

  RenderOutput render(const std::vector<PoseF>& poses, const std::vector<Material>& materials,
                      const Light& light, const cv::Mat& background_bgr) override {
    const SampleImage& centres = rasterise(scene_, poses, centres_, scratch_);
    RenderOutput out = depth_and_labels(centres);
    const SampleImage& img = s_ > 1 ? rasterise(scene_, poses, samples_, super_) : centres;  // the colour samples
    std::vector<Eigen::Vector3f> normals(scene_.triangles.size());
    for (size_t t = 0; t < normals.size(); ++t) {
      const Vec3 n = rotate(poses[scene_.triangle_mesh[t]], scene_.normals[t]);
      normals[t] = {n.x, n.y, n.z};
    }
    out.color.create(height_, width_, CV_8UC3);
    const float inv_samples = 1.f / static_cast<float>(s_ * s_);
    for (int i = 0; i < height_; ++i)
      for (int j = 0; j < width_; ++j) {
        const cv::Vec3b bg_bgr = background_bgr.empty() ? cv::Vec3b(0, 0, 0) : background_bgr.at<cv::Vec3b>(i, j);
        const Eigen::Vector3f bg = Eigen::Vector3f(bg_bgr[2], bg_bgr[1], bg_bgr[0]) * (1.f / 255.f);  // RGB
        Eigen::Vector3f sum = Eigen::Vector3f::Zero();
        bool any = false;
        for (int b = 0; b < s_; ++b)
          for (int a = 0; a < s_; ++a) {
            const int sx = j * s_ + a, sy = i * s_ + b;
            const size_t k = static_cast<size_t>(sy) * img.width + sx;
            const uint32_t t = img.id[k];
            any = any || t != kNoTriangle;
            sum += t == kNoTriangle ? bg
                                    : shade(samples_, normals[t], materials[scene_.triangle_mesh[t]], light,
                                            img.depth[k], sx, sy);
          }
        // A pixel that nothing covers keeps the background as it was.
        const Eigen::Vector3f c = sum * inv_samples;
        out.color.at<cv::Vec3b>(i, j) = any ? cv::Vec3b(to_byte(c.z()), to_byte(c.y()), to_byte(c.x())) : bg_bgr;
      }
    return out;
  }

  RenderOutput render_depth_labels(const std::vector<PoseF>& poses) override {
    return depth_and_labels(rasterise(scene_, poses, centres_, scratch_));
  }

 private:
  RenderOutput depth_and_labels(const SampleImage& centres) {
    RenderOutput out;
    // Last call's buffers when nobody holds them any more (fresh pages cost
    // more than the copy); a caller that kept them keeps them.
    for (cv::Mat* m : {&held_depth_, &held_label_})
      if (m->u && m->u->refcount > 1) m->release();
    held_depth_.create(height_, width_, CV_32F);
    held_label_.create(height_, width_, CV_32S);
    out.depth = held_depth_;
    out.label = held_label_;
    for (int i = 0; i < height_; ++i) {
      const size_t row = static_cast<size_t>(i) * width_;
      std::copy_n(&centres.depth[row], width_, out.depth.ptr<float>(i));
      int32_t* label = out.label.ptr<int32_t>(i);
      for (int j = 0; j < width_; ++j) {
        const uint32_t t = centres.id[row + j];
        label[j] = t == kNoTriangle ? -1 : static_cast<int32_t>(scene_.triangle_mesh[t]);
      }
    }
    return out;
  }

  std::string name_ = "cpu";
  SceneGeometry scene_;
  int s_, width_, height_;
  SampleGrid centres_, samples_;
  SampleImage scratch_, super_;        // kept between calls
  cv::Mat held_depth_, held_label_;
};

}  // namespace

std::unique_ptr<Backend> make_cpu_backend(const Camera& camera, SceneGeometry scene, int supersample) {
  return std::make_unique<CpuBackend>(camera, std::move(scene), supersample);
}

}  // namespace linktrack::render_detail
