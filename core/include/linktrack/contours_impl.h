// Implementation of sample_contours (included by contours.h). Written so that
// shaders/engine_score.comp can mirror it operation by operation: the same
// float expressions in the same order (the shader marks them `precise` so the
// compiler cannot fuse them differently).
#pragma once

#include <cmath>

namespace linktrack {

namespace detail {

struct Projected {
  float u, v, z;
  bool ok;
};

// Camera-frame point and its pixel; ok = false in front of the near plane.
inline Projected project_point(const float* r, const float* t, const float* p, const PinholeF& cam, float near_m) {
  const float x = r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + t[0];
  const float y = r[3] * p[0] + r[4] * p[1] + r[5] * p[2] + t[1];
  const float z = r[6] * p[0] + r[7] * p[1] + r[8] * p[2] + t[2];
  if (z < near_m) return {0.f, 0.f, z, false};
  const float xn = x * (1.f / z), yn = y * (1.f / z);  // one division (the kernel's costliest step)
  return {cam.fx * xn + cam.skew * yn + cam.cx, cam.fy * yn + cam.cy, z, true};
}

inline bool test_bit(const std::vector<uint32_t>& b, uint32_t i) { return (b[i >> 5] >> (i & 31u)) & 1u; }
inline void set_bit(std::vector<uint32_t>& b, uint32_t i) { b[i >> 5] |= 1u << (i & 31u); }

}  // namespace detail

template <class Emit>
void sample_contours(const ContourTable& table, const PoseF& T, const PinholeF& cam, float spacing_px,
                     float near_m, ContourScratch& scratch, Emit&& emit, std::vector<ContourSample>* out) {
  using detail::Projected;
  const auto& segs = table.segments;
  const uint32_t n = static_cast<uint32_t>(segs.size());
  const float* r = T.r;
  const float* t = T.t;
  const std::array<float, 3> c = camera_centre(T);

  auto put = [&](float u, float v, float z, float du, float dv, const Eigen::Vector3f& model) {
    emit(u, v, z, du, dv);
    if (out) {
      const float len = std::sqrt(du * du + dv * dv);
      Eigen::Vector2f dir = len > 0.f ? Eigen::Vector2f(du / len, dv / len) : Eigen::Vector2f(1.f, 0.f);
      out->push_back({Eigen::Vector2f(u, v), dir, model, z});
    }
  };

  // Pass 1, in table order: classify, sample the long contour segments, mark the short ones.
  scratch.is_short.assign(table.words(), 0u);
  scratch.used.assign(table.words(), 0u);
  for (uint32_t i = 0; i < n; ++i) {
    const PackedSegment& s = segs[i];
    if (!segment_is_contour(s, c)) continue;
    const Projected a = detail::project_point(r, t, s.p0, cam, near_m);
    const Projected b = detail::project_point(r, t, s.p1, cam, near_m);
    if (!a.ok || !b.ok) continue;
    const float du = b.u - a.u, dv = b.v - a.v;
    const float len = std::sqrt(du * du + dv * dv);
    if (len < spacing_px) {
      detail::set_bit(scratch.is_short, i);
      continue;
    }
    const int k_n = static_cast<int>(std::floor(len / spacing_px));
    const float step = 1.f / static_cast<float>(k_n);
    for (int k = 0; k < k_n; ++k) {
      const float tk = (static_cast<float>(k) + 0.5f) * step;
      // Image fraction tk -> fraction along the 3D segment (perspective).
      const float t3 = tk * a.z / (tk * a.z + (1.f - tk) * b.z);
      const float z = a.z + t3 * (b.z - a.z);
      Eigen::Vector3f m = Eigen::Vector3f::Zero();
      if (out) {
        const Eigen::Vector3f p0(s.p0[0], s.p0[1], s.p0[2]), p1(s.p1[0], s.p1[1], s.p1[2]);
        m = p0 + t3 * (p1 - p0);
      }
      put(a.u + tk * du, a.v + tk * dv, z, du, dv, m);
    }
  }

  // Pass 2: walk the chains of short contour segments, joining them into runs.
  for (uint32_t start = 0; start < n; ++start) {
    if (!detail::test_bit(scratch.is_short, start) || detail::test_bit(scratch.used, start)) continue;
    bool run_open = false;
    float run_len = 0.f, au = 0.f, av = 0.f, az = 0.f, bu = 0.f, bv = 0.f, bz = 0.f;
    const float* run_a = nullptr;  // link-frame ends of the run (for export)
    const float* run_b = nullptr;
    auto close_run = [&]() {
      if (run_open && run_len >= 0.5f * spacing_px) {
        // The image midpoint of the run's chord is the 3D chord's point at
        // t3 = az / (az + bz) (perspective), at depth 2 az bz / (az + bz).
        const float t3 = az / (az + bz);
        Eigen::Vector3f m = Eigen::Vector3f::Zero();
        if (out) m = Eigen::Vector3f(run_a) + t3 * (Eigen::Vector3f(run_b) - Eigen::Vector3f(run_a));
        put(0.5f * (au + bu), 0.5f * (av + bv), 2.f * az * bz / (az + bz), bu - au, bv - av, m);
      }
      run_open = false;
    };
    uint32_t cur = start;
    uint32_t entry = segs[cur].v0;  // the walk enters `cur` at this vertex
    for (;;) {
      detail::set_bit(scratch.used, cur);
      const PackedSegment& s = segs[cur];
      const bool forward = s.v0 == entry;
      const float* pa = forward ? s.p0 : s.p1;
      const float* pb = forward ? s.p1 : s.p0;
      const uint32_t exit = forward ? (s.v1 & kVertexMask) : s.v0;
      const Projected a = detail::project_point(r, t, pa, cam, near_m);
      const Projected b = detail::project_point(r, t, pb, cam, near_m);
      const float du = b.u - a.u, dv = b.v - a.v;
      const float len = std::sqrt(du * du + dv * dv);
      if (run_open) {
        bu = b.u, bv = b.v, bz = b.z, run_b = pb;
        run_len += len;
      } else {
        run_open = true;
        au = a.u, av = a.v, az = a.z, bu = b.u, bv = b.v, bz = b.z, run_a = pa, run_b = pb;
        run_len = len;
      }
      if (run_len > spacing_px) close_run();
      // The next segment: the lowest-index unused short contour segment at the exit vertex.
      uint32_t next = n;
      for (uint32_t k = table.vertex_offsets[exit]; k < table.vertex_offsets[exit + 1]; ++k) {
        const uint32_t j = table.vertex_segments[k];
        if (detail::test_bit(scratch.is_short, j) && !detail::test_bit(scratch.used, j)) {
          next = j;
          break;
        }
      }
      if (next == n) break;
      cur = next;
      entry = exit;
    }
    close_run();
  }
}

}  // namespace linktrack
