// Which segments of a link keep their classification (contour or not) over a
// whole set of hypotheses, decided once per set from a bound on the camera
// centres: the device path classifies per hypothesis only the rest.
//
// A face's test, dot(n, c) > d, has the same answer for every centre c within
// the sphere (m, r) when |dot(n, m) - d| exceeds r |n| plus a margin that
// covers the float rounding of the per-hypothesis test. A segment is certain
// when its outcome is: both faces certain, or, for a crease, one face
// certainly front-facing (a contour whatever the other does).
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
  std::vector<uint32_t> list;       // the uncertain segments, ascending
  uint32_t crease_count = 0;        // how many of `list` are creases (they come first, as in the table)
};

// centres: the camera centres in the link frame (camera_centre()) of the set.
ContourBounds contour_bounds(const ContourTable& table, const std::vector<std::array<float, 3>>& centres);

}  // namespace linktrack
