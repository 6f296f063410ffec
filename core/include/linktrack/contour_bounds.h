// What a link's segments do over a whole set of hypotheses, decided once per
// set from bounds, so that the device path does per hypothesis only the rest.
//
// Classification: a face's test, dot(n, c) > d, has the same answer for every
// camera centre c within the sphere (m, r) when |dot(n, m) - d| exceeds r |n|
// plus a margin that covers the float rounding of the per-hypothesis test. A
// segment is certain when its outcome is: both faces certain, or, for a
// crease, one face certainly front-facing (a contour whatever the other does).
//
// Length: a segment of 3D length L projects to at most L k pixels, where k
// bounds the projection's derivative over the mesh's bounding sphere at every
// hypothesis (from the nearest depth and the widest angle off the axis).
// Segments with L k well below the spacing are short at every hypothesis;
// when the sphere stays beyond the near plane they are visible too.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "linktrack/contours.h"

namespace linktrack {

struct ContourBounds {
  std::vector<uint32_t> contour;    // per word of the table's bit sets: segments that are always contours
  std::vector<uint32_t> uncertain;  // per word: segments to classify per hypothesis
  std::vector<uint32_t> first;      // per word: position in `list` of its first uncertain segment
  std::vector<uint32_t> always_short;  // per word: segments visible and shorter than the spacing at every hypothesis
  std::vector<uint32_t> list;       // the uncertain segments, ascending
  uint32_t crease_count = 0;        // how many of `list` are creases (they come first, as in the table)
};

ContourBounds contour_bounds(const ContourTable& table, const std::vector<PoseF>& hypotheses, const PinholeF& camera,
                             float spacing_px, float near_m);

}  // namespace linktrack
