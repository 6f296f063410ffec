#include "json_util.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "input_limits.h"
#include "linktrack/error.h"

namespace linktrack::detail {

Json read_json_file(const std::string& path) {
  const std::string text = read_regular_file(path, "file");
  // nlohmann-json recurses once per level: bound the depth before it parses.
  check_json_nesting(text, path);
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& e) {
    size_t line = 1, col = 1;
    for (size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') ++line, col = 1;
      else ++col;
    }
    std::string msg = e.what();
    auto p = msg.find("parse error");
    throw FormatError(path + ": line " + std::to_string(line) + ", column " + std::to_string(col) +
                      ": not valid JSON (" + (p == std::string::npos ? msg : msg.substr(p)) + ")");
  } catch (const Json::exception& e) {
    // e.g. a number too large for a double (1e999): not finite.
    std::string msg = e.what();
    auto p = msg.find(']');
    throw FormatError(path + ": not valid JSON: " + (p == std::string::npos ? msg : msg.substr(p + 2)));
  }
}

void write_json_file(const std::string& path, const Json& j) {
  std::ofstream f(path);
  if (!f) throw FileError(path + ": cannot write file");
  f << j.dump(1) << "\n";
  if (!f) throw FileError(path + ": write failed");
}

const Json& require(const Json& obj, const char* key, const std::string& file, const std::string& field) {
  if (!obj.is_object()) throw FormatError(file + ": " + field + ": expected an object");
  auto it = obj.find(key);
  if (it == obj.end())
    throw FormatError(file + ": " + (field.empty() ? "" : field + ": ") + "missing key '" + key + "'");
  return *it;
}

std::string brief(const Json& v) {
  constexpr size_t kMax = 60;
  std::string s = v.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (s.size() > kMax) s = s.substr(0, kMax) + "...";
  return s;
}

double get_number(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_number()) throw FormatError(file + ": " + field + ": expected a number, found " + brief(v));
  double x = v.get<double>();
  if (!std::isfinite(x)) throw FormatError(file + ": " + field + ": number is not finite");
  return x;
}

std::string get_string(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_string()) throw FormatError(file + ": " + field + ": expected a string, found " + brief(v));
  return v.get<std::string>();
}

int get_int(const Json& v, const std::string& file, const std::string& field, int lo, int hi) {
  const double x = get_number(v, file, field);
  if (x != std::floor(x)) throw FormatError(file + ": " + field + ": expected an integer, found " + brief(v));
  if (x < lo || x > hi)
    throw FormatError(file + ": " + field + ": " + brief(v) + " is outside [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "]");
  return static_cast<int>(x);
}

Eigen::Vector3d get_vec3(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_array() || v.size() != 3)
    throw FormatError(file + ": " + field + ": expected a list of 3 numbers");
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) out[i] = get_number(v[i], file, field + "[" + std::to_string(i) + "]");
  return out;
}

namespace {
template <int N>
Eigen::Matrix<double, N, N> get_mat(const Json& v, const std::string& file, const std::string& field) {
  const std::string shape = std::to_string(N) + "x" + std::to_string(N);
  if (!v.is_array() || v.size() != N)
    throw FormatError(file + ": " + field + ": expected a " + shape + " matrix (a list of " +
                      std::to_string(N) + " rows)");
  Eigen::Matrix<double, N, N> M;
  for (int r = 0; r < N; ++r) {
    if (!v[r].is_array() || v[r].size() != N)
      throw FormatError(file + ": " + field + "[" + std::to_string(r) + "]: expected a row of " +
                        std::to_string(N) + " numbers");
    for (int c = 0; c < N; ++c)
      M(r, c) = get_number(v[r][c], file, field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
  }
  return M;
}
}  // namespace

Eigen::Matrix4d get_mat4(const Json& v, const std::string& file, const std::string& field) {
  return get_mat<4>(v, file, field);
}
Eigen::Matrix3d get_mat3(const Json& v, const std::string& file, const std::string& field) {
  return get_mat<3>(v, file, field);
}

std::string dirname(const std::string& path) {
  auto p = path.find_last_of('/');
  if (p == std::string::npos) return ".";
  if (p == 0) return "/";
  return path.substr(0, p);
}

std::string join_path(const std::string& dir, const std::string& rel) {
  if (!rel.empty() && rel[0] == '/') return rel;
  if (dir.empty() || dir == ".") return rel;
  return dir + "/" + rel;
}

}  // namespace linktrack::detail
