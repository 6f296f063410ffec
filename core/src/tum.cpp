#include "linktrack/tum.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "input_limits.h"
#include "linktrack/error.h"

namespace linktrack {

std::map<int, Pose> read_tum(const std::string& path, double fps) {
  if (!(fps > 0) || !std::isfinite(fps)) throw Error(path + ": fps must be a positive number");
  std::istringstream f(detail::read_regular_file(path, "trajectory file"));
  std::map<int, Pose> out;
  std::string line;
  int line_no = 0;
  while (std::getline(f, line)) {
    ++line_no;
    auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::vector<std::string> tok;
    std::string t;
    while (ls >> t) tok.push_back(t);
    if (tok.empty()) continue;
    const std::string where = path + ": line " + std::to_string(line_no);
    if (tok.size() != 8)
      throw FormatError(where + ": expected 8 fields (timestamp tx ty tz qx qy qz qw), found " +
                        std::to_string(tok.size()));
    double v[8];
    for (int i = 0; i < 8; ++i) {
      char* end = nullptr;
      v[i] = std::strtod(tok[i].c_str(), &end);
      if (end == tok[i].c_str() || *end != '\0')
        throw FormatError(where + ": field " + std::to_string(i + 1) + " '" + tok[i] + "' is not a number");
      if (!std::isfinite(v[i]))
        throw FormatError(where + ": field " + std::to_string(i + 1) + " is not finite");
    }
    const double at = v[0] * fps;
    if (at < -0.5) throw FormatError(where + ": negative timestamp");
    if (!(at < kMaxTumFrame))
      throw FormatError(where + ": timestamp " + tok[0] + " is past frame " + std::to_string(kMaxTumFrame) +
                        " at " + detail::shown(fps) + " fps");
    const int frame = static_cast<int>(std::lround(at));
    // The quaternion must be a rotation as written, not renormalised from
    // anything: scaled by its largest entry first so that 1e200 cannot overflow.
    const double qmax = std::max({std::abs(v[4]), std::abs(v[5]), std::abs(v[6]), std::abs(v[7])});
    const double qnorm = qmax > 0 ? qmax * std::sqrt((v[4] / qmax) * (v[4] / qmax) + (v[5] / qmax) * (v[5] / qmax) +
                                                     (v[6] / qmax) * (v[6] / qmax) + (v[7] / qmax) * (v[7] / qmax))
                                  : 0.0;
    if (!(std::abs(qnorm - 1.0) <= kTumQuaternionTolerance))
      throw FormatError(where + ": quaternion (qx qy qz qw) has length " + detail::shown(qnorm) +
                        ", expected 1 within " + detail::shown(kTumQuaternionTolerance));
    if (out.count(frame))
      throw FormatError(where + ": a second pose for frame " + std::to_string(frame) +
                        " (timestamp " + tok[0] + ")");
    out.emplace(frame, pose_from_tum({v[1], v[2], v[3], v[4], v[5], v[6], v[7]}, where));
  }
  return out;
}

void write_tum(const std::string& path, const std::vector<int>& frames, const std::vector<Pose>& poses,
               double fps, const std::string& comment) {
  if (frames.size() != poses.size()) throw Error("write_tum: frames and poses differ in length");
  std::ofstream f(path);
  if (!f) throw FileError(path + ": cannot write trajectory file");
  if (!comment.empty()) f << "# " << comment << "\n";
  f << "# timestamp tx ty tz qx qy qz qw\n";
  char buf[256];
  for (size_t i = 0; i < poses.size(); ++i) {
    auto p = pose_to_tum(poses[i]);
    std::snprintf(buf, sizeof buf, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", frames[i] / fps, p[0],
                  p[1], p[2], p[3], p[4], p[5], p[6]);
    f << buf;
  }
  if (!f) throw FileError(path + ": write failed");
}

}  // namespace linktrack
