// The yardstick of the edge stage's speed: OpenCV's own grey Canny and exact
// Euclidean distance transform of one frame, the least an edge-distance
// front end costs on a machine. `linktrack bench edges` and `bench track`
// time it in turn with EdgeExtractor::process and report the ratio.
//
//   EdgeReferenceTimings t = opencv_edge_reference(bgr, 30, 90);
#pragma once

#include <opencv2/core.hpp>

namespace linktrack {

struct EdgeReferenceTimings {
  double grey_ms = 0, canny_ms = 0, distance_ms = 0, total_ms = 0;
  int edge_pixels = 0;  // Canny's, for a check that the reference did its work
};

// bgr_or_grey: CV_8UC3 (BGR) or CV_8UC1. Grey conversion, cv::Canny (3x3
// Sobel, L2 magnitude, the given thresholds) and cv::distanceTransform
// (DIST_L2, DIST_MASK_PRECISE) of the non-edge pixels, each timed.
EdgeReferenceTimings opencv_edge_reference(const cv::Mat& bgr_or_grey, double canny_low, double canny_high);

}  // namespace linktrack
