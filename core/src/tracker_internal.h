// Internal: what the tracker's stage files (tracker.cpp, reacquire.cpp) share.
#pragma once

#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/edges.h"

namespace linktrack::detail {

// The edge tangents, when the edge stage made them.
inline const cv::Mat* edge_directions(const EdgeResult& edges) { return edges.direction.empty() ? nullptr : &edges.direction; }

// Twice the 90th percentile of the vertices' distances from the link's axis:
// the tube, not the rare part that sticks out (link_state.cpp).
double tube_width(const Link& link);

}  // namespace linktrack::detail
