// TUM trajectory files: one pose per line, `timestamp tx ty tz qx qy qz qw`,
// `#` starts a comment. A line maps to frame round(timestamp * fps).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "linktrack/pose.h"

namespace linktrack {

// Largest frame index a timestamp may map to.
constexpr int kMaxTumFrame = 1 << 30;
// How far a quaternion's length may be from 1: room for files written with
// few decimals, none for a quaternion that is not a rotation.
constexpr double kTumQuaternionTolerance = 1e-3;

// Frame index -> pose. FileError when unreadable; FormatError naming the file
// and line for a short line, a non-numeric or non-finite field, a timestamp
// out of range (negative or past kMaxTumFrame), a quaternion whose length is
// not 1 within kTumQuaternionTolerance, or a repeated frame.
std::map<int, Pose> read_tum(const std::string& path, double fps);

// Writes one line per pose, frame i at timestamp frames[i] / fps (6+ decimals).
void write_tum(const std::string& path, const std::vector<int>& frames,
               const std::vector<Pose>& poses, double fps, const std::string& comment = "");

}  // namespace linktrack
