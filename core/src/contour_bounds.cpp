#include "linktrack/contour_bounds.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

namespace linktrack {

namespace {

enum class Side { Back, Front, Either };

// The largest projected length per metre of any segment of the mesh within
// the sphere (centre, radius) at pose T; infinite when the sphere may reach
// the near plane.
double projection_gain(const PoseF& T, const Eigen::Vector3d& centre, double radius, const PinholeF& cam,
                       double near_m) {
  Eigen::Vector3d p(T.t[0], T.t[1], T.t[2]);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) p[i] += T.r[3 * i + j] * centre[j];
  const double z_min = p.z() - radius;
  // The margin: the float z of a point at z_min may round below it.
  if (!(z_min > near_m + 1e-6) || !(z_min > 0.0)) return std::numeric_limits<double>::infinity();
  // |x/z| and |y/z| over the sphere, and the derivative of (x/z, y/z) along a unit step: sqrt(1 + (x/z)^2) / z.
  const double X = (std::abs(p.x()) + radius) / z_min, Y = (std::abs(p.y()) + radius) / z_min;
  const double A = std::sqrt(1.0 + X * X) / z_min, B = std::sqrt(1.0 + Y * Y) / z_min;
  const double du = std::abs(cam.fx) * A + std::abs(cam.skew) * B, dv = std::abs(cam.fy) * B;
  return std::sqrt(du * du + dv * dv);
}

}  // namespace

ContourBounds contour_bounds(const ContourTable& table, const std::vector<PoseF>& hypotheses, const PinholeF& camera,
                             float spacing_px, float near_m) {
  const uint32_t n = static_cast<uint32_t>(table.segments.size()), words = table.words();
  ContourBounds out;
  out.contour.assign(words, 0u);
  out.uncertain.assign(words, 0u);
  out.first.assign(words, 0u);
  out.always_short.assign(words, 0u);
  if (hypotheses.empty()) return out;
  std::vector<std::array<float, 3>> centres;
  for (const PoseF& T : hypotheses) centres.push_back(camera_centre(T));
  // The bounding sphere about the centres' mean (not the smallest, but close for grids).
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& c : centres) m += Eigen::Vector3d(c[0], c[1], c[2]);
  m /= static_cast<double>(centres.size());
  double r = 0.0;
  for (const auto& c : centres) r = std::max(r, (Eigen::Vector3d(c[0], c[1], c[2]) - m).norm());
  const double reach = m.norm() + r;
  auto side = [&](const float* nf, float d) {
    const Eigen::Vector3d nv(nf[0], nf[1], nf[2]);
    const double s = nv.dot(m) - d, nn = nv.norm();
    // The float test rounds each product and sum: 1e-5 relative is far above that error.
    const double margin = r * nn + 1e-5 * (nn * reach + std::abs(d)) + 1e-12;
    return s > margin ? Side::Front : s < -margin ? Side::Back : Side::Either;
  };
  // Lengths: the mesh's bounding sphere, the largest gain over the set.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Eigen::Vector3f& v : table.vertices) lo = lo.cwiseMin(v.cast<double>()), hi = hi.cwiseMax(v.cast<double>());
  const Eigen::Vector3d box_centre = 0.5 * (lo + hi);
  double radius = 0.0;
  for (const Eigen::Vector3f& v : table.vertices) radius = std::max(radius, (v.cast<double>() - box_centre).norm());
  double gain = 0.0;
  for (const PoseF& T : hypotheses) gain = std::max(gain, projection_gain(T, box_centre, radius * (1.0 + 1e-6), camera, near_m));
  // The float projection and length are off by far less than 0.01 px at image scales.
  const double max_len = std::isfinite(gain) && gain > 0.0 ? (spacing_px - 0.01) / gain : -1.0;
  for (uint32_t i = 0; i < n; ++i) {
    const PackedSegment& s = table.segments[i];
    const Eigen::Vector3d p0(s.p0[0], s.p0[1], s.p0[2]), p1(s.p1[0], s.p1[1], s.p1[2]);
    if ((p1 - p0).norm() < max_len) out.always_short[i >> 5] |= 1u << (i & 31u);
    const Side f0 = side(s.n0, s.d0), f1 = side(s.n1, s.d1);
    const bool crease = (s.v1 & kSegmentCrease) != 0;
    bool certain, contour;
    if (crease) {
      contour = f0 == Side::Front || f1 == Side::Front;
      certain = contour || (f0 == Side::Back && f1 == Side::Back);
    } else {
      certain = f0 != Side::Either && f1 != Side::Either;
      contour = certain && f0 != f1;
    }
    const uint32_t bit = 1u << (i & 31u);
    if (!certain) {
      out.uncertain[i >> 5] |= bit;
      out.list.push_back(i);
      if (crease) ++out.crease_count;
    } else if (contour) {
      out.contour[i >> 5] |= bit;
    }
  }
  for (uint32_t w = 0, pos = 0; w < words; ++w) {
    out.first[w] = pos;
    pos += static_cast<uint32_t>(__builtin_popcount(out.uncertain[w]));
  }
  return out;
}

}  // namespace linktrack
