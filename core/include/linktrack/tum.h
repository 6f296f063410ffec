// TUM trajectory files: one pose per line, `timestamp tx ty tz qx qy qz qw`,
// `#` starts a comment. A line maps to frame round(timestamp * fps).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "linktrack/pose.h"

namespace linktrack {

// Frame index -> pose. FileError when unreadable; FormatError naming the file
// and line for a short line, a non-numeric field or a repeated frame.
std::map<int, Pose> read_tum(const std::string& path, double fps);

// Writes one line per pose, frame i at timestamp frames[i] / fps (6+ decimals).
void write_tum(const std::string& path, const std::vector<int>& frames,
               const std::vector<Pose>& poses, double fps, const std::string& comment = "");

}  // namespace linktrack
