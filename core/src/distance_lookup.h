// Internal: reading the distance image between pixel centres, for the
// continuous fits (align.cpp, chain_align.cpp).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace linktrack::detail {

// Bilinear distance and its gradient at (u, v); false outside the image.
inline bool bilinear_distance(const cv::Mat& D, double u, double v, double& d, Eigen::Vector2d& grad) {
  if (!(u >= 0 && v >= 0 && u <= D.cols - 1.001 && v <= D.rows - 1.001)) return false;
  const int x = static_cast<int>(u), y = static_cast<int>(v);
  const double fx = u - x, fy = v - y;
  const float* r0 = D.ptr<float>(y);
  const float* r1 = D.ptr<float>(y + 1);
  const double a = r0[x], b = r0[x + 1], c = r1[x], e = r1[x + 1];
  d = (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * e);
  grad.x() = (1 - fy) * (b - a) + fy * (e - c);
  grad.y() = (1 - fx) * (c - a) + fx * (e - b);
  return true;
}

}  // namespace linktrack::detail
