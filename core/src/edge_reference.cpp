// OpenCV's grey Canny + exact distance transform, timed (edge_reference.h).
#include "linktrack/edge_reference.h"

#include <chrono>

#include <opencv2/imgproc.hpp>

#include "linktrack/error.h"

namespace linktrack {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace

EdgeReferenceTimings opencv_edge_reference(const cv::Mat& image, double canny_low, double canny_high) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw FormatError("opencv_edge_reference: image: expected a non-empty 8-bit BGR or grey image");
  // Buffers kept between calls, as the edge stage keeps its own: fresh pages
  // would time the allocator, not the algorithms.
  thread_local cv::Mat grey, edges, distance;
  EdgeReferenceTimings t;
  const auto t_start = Clock::now();
  auto t0 = t_start;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else image.copyTo(grey);
  t.grey_ms = ms_since(t0);
  t0 = Clock::now();
  cv::Canny(grey, edges, canny_low, canny_high, 3, true);
  t.canny_ms = ms_since(t0);
  t0 = Clock::now();
  // distanceTransform measures to the nearest zero pixel: edges become 0.
  cv::bitwise_not(edges, edges);
  cv::distanceTransform(edges, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  t.distance_ms = ms_since(t0);
  t.total_ms = ms_since(t_start);
  t.edge_pixels = static_cast<int>(edges.total()) - cv::countNonZero(edges);
  return t;
}

}  // namespace linktrack
