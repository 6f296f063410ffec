#include "linktrack/contour_bounds.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace linktrack {

namespace {

enum class Side { Back, Front, Either };

}  // namespace

ContourBounds contour_bounds(const ContourTable& table, const std::vector<std::array<float, 3>>& centres) {
  const uint32_t n = static_cast<uint32_t>(table.segments.size()), words = table.words();
  ContourBounds out;
  out.contour.assign(words, 0u);
  out.uncertain.assign(words, 0u);
  out.first.assign(words, 0u);
  if (centres.empty()) return out;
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
  for (uint32_t i = 0; i < n; ++i) {
    const PackedSegment& s = table.segments[i];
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
