// Internal: the exact Euclidean distance transform of an edge image, with a
// value carried from each pixel's nearest edge pixel (Felzenszwalb &
// Huttenlocher's lower envelope of parabolas, row by row after an exact pass
// down each column). OpenCV's precise transform gives no nearest pixel and
// its labelled one is approximate and took 10 ms at 640x480; this gives both
// in one go; without the nearest value it gives the same distances as
// OpenCV's precise transform, in parallel (2.8 ms against OpenCV's 3.3 ms at
// 640x480 on two cores).
#pragma once

#include <opencv2/core.hpp>

namespace linktrack::detail {

// edges: CV_8U, non-zero on edge pixels. distance: CV_32F, pixels, clamped at
// max_distance. at_edges: CV_32FC2, a value per edge pixel (only those are
// read); `nearest` gets, at every pixel within max_distance of an edge, the
// value of its nearest edge pixel (of equally near ones, that in the lowest
// column, then the lowest row), elsewhere (0, 0). Both null: the distance only.
// Only edge pixels within max_distance enter the row pass: the distances and
// values within it are those of the unbounded transform, bit for bit (the
// squared distances are integers, their order exact in float).
void edge_distance_transform(const cv::Mat& edges, float max_distance, const cv::Mat* at_edges, cv::Mat& distance,
                             cv::Mat* nearest);

}  // namespace linktrack::detail
