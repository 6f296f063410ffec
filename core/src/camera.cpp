#include "linktrack/camera.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "input_limits.h"
#include "json_util.h"
#include "linktrack/error.h"

namespace linktrack {

Camera::Camera(const Eigen::Matrix3d& K, std::vector<double> dist, int width, int height,
               const std::string& where)
    : K_(K), dist_(std::move(dist)), width_(width), height_(height) {
  if (!K.allFinite()) throw FormatError(where + ": K has a non-finite number");
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0))
    throw FormatError(where + ": K: focal lengths K[0][0] and K[1][1] must be positive");
  if (std::abs(K(1, 0)) > 1e-12 || std::abs(K(2, 0)) > 1e-12 || std::abs(K(2, 1)) > 1e-12 ||
      std::abs(K(2, 2) - 1.0) > 1e-9)
    throw FormatError(where + ": K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]");
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide)
    throw FormatError(where + ": image size must be 1.." + std::to_string(kMaxImageSide) + " pixels a side, found " +
                      std::to_string(width) + "x" + std::to_string(height));
  for (double d : dist_)
    if (!std::isfinite(d)) throw FormatError(where + ": dist has a non-finite number");
  const size_t n = dist_.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    throw FormatError(where + ": dist: expected 0, 4, 5, 8, 12 or 14 OpenCV coefficients, found " +
                      std::to_string(n));
}

bool Camera::has_distortion() const {
  for (double d : dist_)
    if (d != 0.0) return true;
  return false;
}

Eigen::Vector2d Camera::project_pinhole(const Eigen::Vector3d& p) const {
  if (!(p.z() > 0)) return Eigen::Vector2d::Constant(NAN);
  const double x = p.x() / p.z(), y = p.y() / p.z();
  return {K_(0, 0) * x + K_(0, 1) * y + K_(0, 2), K_(1, 1) * y + K_(1, 2)};
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& p) const {
  if (!has_distortion()) return project_pinhole(p);
  if (!(p.z() > 0)) return Eigen::Vector2d::Constant(NAN);
  double x = p.x() / p.z(), y = p.y() / p.z();
  auto d = [&](size_t i) { return i < dist_.size() ? dist_[i] : 0.0; };
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1 + d(0) * r2 + d(1) * r4 + d(4) * r6) / (1 + d(5) * r2 + d(6) * r4 + d(7) * r6);
  const double xd = x * radial + 2 * d(2) * x * y + d(3) * (r2 + 2 * x * x) + d(8) * r2 + d(9) * r4;
  const double yd = y * radial + d(2) * (r2 + 2 * y * y) + 2 * d(3) * x * y + d(10) * r2 + d(11) * r4;
  return {K_(0, 0) * xd + K_(0, 1) * yd + K_(0, 2), K_(1, 1) * yd + K_(1, 2)};
}

Eigen::Vector2d Camera::undistort_pixel(const Eigen::Vector2d& px) const {
  if (!has_distortion()) return px;
  cv::Mat K(3, 3, CV_64F), D(1, static_cast<int>(dist_.size()), CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = K_(r, c);
  for (size_t i = 0; i < dist_.size(); ++i) D.at<double>(0, static_cast<int>(i)) = dist_[i];
  std::vector<cv::Point2d> in{{px.x(), px.y()}}, out;
  cv::undistortPoints(in, out, K, D, cv::noArray(), K);
  return {out[0].x, out[0].y};
}

Camera Camera::undistorted() const { return Camera(K_, {}, width_, height_); }

std::string Camera::to_string() const {
  std::ostringstream s;
  s << width_ << "x" << height_ << " fx=" << fx() << " fy=" << fy() << " cx=" << cx() << " cy=" << cy();
  if (has_distortion()) {
    s << " dist=[";
    for (size_t i = 0; i < dist_.size(); ++i) s << (i ? " " : "") << dist_[i];
    s << "]";
  }
  return s.str();
}

namespace {

Camera from_json_block(const detail::Json& c, const std::string& path, const std::string& field) {
  const std::string f = field.empty() ? "" : field + ".";
  const int w = detail::get_int(detail::require(c, "width", path, field), path, f + "width", 1, Camera::kMaxImageSide);
  const int h = detail::get_int(detail::require(c, "height", path, field), path, f + "height", 1, Camera::kMaxImageSide);
  Eigen::Matrix3d K = detail::get_mat3(detail::require(c, "K", path, field), path, f + "K");
  std::vector<double> dist;
  if (c.contains("dist") && !c["dist"].is_null()) {
    const auto& d = c["dist"];
    if (!d.is_array()) throw FormatError(path + ": " + f + "dist: expected a list of numbers");
    for (size_t i = 0; i < d.size(); ++i)
      dist.push_back(detail::get_number(d[i], path, f + "dist[" + std::to_string(i) + "]"));
  }
  return Camera(K, dist, w, h, path + ": " + (field.empty() ? "camera" : field));
}

const char* node_kind(const cv::FileNode& n) {
  if (n.isString()) return "a string";
  if (n.isSeq()) return "a list";
  if (n.isMap()) return "a map";
  if (n.isNone() || n.empty()) return "nothing (null)";
  return "a value of another type";
}

// One number; strings, nulls, lists and maps are errors (OpenCV would read
// them as 0 or DBL_MAX).
double scalar(const cv::FileNode& n, const std::string& path, const std::string& field) {
  double x = 0;
  if (n.isInt()) x = static_cast<double>(static_cast<int>(n));
  else if (n.isReal()) x = static_cast<double>(n);
  else throw FormatError(path + ": " + field + ": expected a number, found " + node_kind(n));
  if (!std::isfinite(x)) throw FormatError(path + ": " + field + ": number is not finite");
  return x;
}

int integer(const cv::FileNode& n, const std::string& path, const std::string& field, int lo, int hi) {
  const double x = scalar(n, path, field);
  if (x != std::floor(x))
    throw FormatError(path + ": " + field + ": expected an integer, found " + detail::shown(x));
  if (x < lo || x > hi)
    throw FormatError(path + ": " + field + ": " + detail::shown(x) + " is outside [" + std::to_string(lo) +
                      ", " + std::to_string(hi) + "]");
  return static_cast<int>(x);
}

std::vector<double> numbers_of_list(const cv::FileNode& seq, const std::string& path, const std::string& field) {
  std::vector<double> out;
  int i = 0;
  for (const auto& v : seq) out.push_back(scalar(v, path, field + "[" + std::to_string(i++) + "]"));
  return out;
}

// A matrix node: OpenCV's !!opencv-matrix {rows, cols, dt, data}, a ROS
// {rows, cols, data} map, or a plain list. The values are read as written
// (not converted to `dt`, which would clip or round them) and must fit `dt`;
// rows x cols must match the number of values.
std::vector<double> read_numbers(const cv::FileNode& n, const std::string& path, const std::string& key) {
  if (n.empty() || n.isNone()) return {};
  if (n.isSeq()) return numbers_of_list(n, path, key);
  if (!n.isMap()) throw FormatError(path + ": " + key + ": expected a matrix or a list of numbers, found " + node_kind(n));
  const cv::FileNode data = n["data"];
  if (data.empty()) throw FormatError(path + ": " + key + ": matrix has no 'data'");
  if (!data.isSeq()) throw FormatError(path + ": " + key + ".data: expected a list of numbers, found " + node_kind(data));
  std::vector<double> out = numbers_of_list(data, path, key + ".data");
  const cv::FileNode rows = n["rows"], cols = n["cols"];
  if (!rows.empty() || !cols.empty()) {
    if (rows.empty() || cols.empty()) throw FormatError(path + ": " + key + ": 'rows' and 'cols' go together");
    const int r = integer(rows, path, key + ".rows", 1, 1 << 16);
    const int c = integer(cols, path, key + ".cols", 1, 1 << 16);
    if (static_cast<size_t>(r) * static_cast<size_t>(c) != out.size())
      throw FormatError(path + ": " + key + ": declared " + std::to_string(r) + "x" + std::to_string(c) +
                        " but data holds " + std::to_string(out.size()) + " numbers");
  }
  const cv::FileNode dt = n["dt"];
  if (!dt.empty()) {
    if (!dt.isString()) throw FormatError(path + ": " + key + ".dt: expected a type letter, found " + node_kind(dt));
    const std::string t = static_cast<std::string>(dt);
    double lo = 0, hi = 0;
    if (t == "u") lo = 0, hi = 255;
    else if (t == "c") lo = -128, hi = 127;
    else if (t == "w") lo = 0, hi = 65535;
    else if (t == "s") lo = -32768, hi = 32767;
    else if (t == "i") lo = -2147483648.0, hi = 2147483647.0;
    else if (t == "f") lo = -3.4028234663852886e38, hi = 3.4028234663852886e38;
    else if (t != "d")
      throw FormatError(path + ": " + key + ".dt: '" + t + "' is not one of u c w s i f d (one channel)");
    const bool integral = t != "f" && t != "d";
    for (size_t i = 0; i < out.size() && t != "d"; ++i)
      if ((integral && out[i] != std::floor(out[i])) || out[i] < lo || out[i] > hi)
        throw FormatError(path + ": " + key + ".data[" + std::to_string(i) + "]: " + detail::shown(out[i]) +
                          " does not fit dt '" + t + "'");
  }
  return out;
}

Camera from_filestorage(const std::string& path) {
  std::string text = detail::read_regular_file(path, "calibration file");
  // ROS writes YAML without OpenCV's "%YAML:1.0" directive, which OpenCV requires.
  const bool is_xml = text.find("<opencv_storage") != std::string::npos || text.rfind("<?xml", 0) == 0;
  if (is_xml && text.rfind("<?xml", 0) != 0) text = "<?xml version=\"1.0\"?>\n" + text;
  if (!is_xml && text.rfind("%YAML", 0) != 0) text = "%YAML:1.0\n---\n" + text;
  // OpenCV's parsers recurse per level and read past some malformed ends:
  // check the text they will see first.
  if (is_xml) detail::check_xml_structure(text, path);
  else detail::check_yaml_structure(text, path);
  cv::FileStorage fs;
  try {
    if (!fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY))
      throw FormatError(path + ": not a readable OpenCV/ROS calibration file");
  } catch (const cv::Exception& e) {
    throw FormatError(path + ": not a readable OpenCV/ROS calibration file (" + e.msg + ")");
  } catch (const std::exception& e) {
    // OpenCV's parsers also fail with standard exceptions (a key of negative length).
    throw FormatError(path + ": not a readable OpenCV/ROS calibration file (" + e.what() + ")");
  }
  try {
    const cv::FileNode root = fs.root();
    if (!root.isMap()) throw FormatError(path + ": expected a map of calibration keys at the top level");
    auto size = [&](const char* a, const char* b) {
      cv::FileNode n = root[a];
      const char* key = a;
      if (n.empty() && b) n = root[b], key = b;
      if (n.empty()) throw FormatError(path + ": missing key '" + std::string(a) + "'");
      return integer(n, path, key, 1, Camera::kMaxImageSide);
    };
    std::vector<double> k = read_numbers(root["camera_matrix"], path, "camera_matrix");
    if (k.empty()) throw FormatError(path + ": missing key 'camera_matrix'");
    if (k.size() != 9)
      throw FormatError(path + ": camera_matrix: expected 9 numbers, found " + std::to_string(k.size()));
    Eigen::Matrix3d K;
    for (int i = 0; i < 9; ++i) K(i / 3, i % 3) = k[i];
    std::vector<double> d = read_numbers(root["distortion_coefficients"], path, "distortion_coefficients");
    if (d.empty()) d = read_numbers(root["D"], path, "D");
    const int w = size("image_width", "width");
    const int h = size("image_height", "height");
    return Camera(K, d, w, h, path);
  } catch (const Error&) {
    throw;
  } catch (const cv::Exception& e) {
    throw FormatError(path + ": " + e.msg);
  } catch (const std::exception& e) {
    throw FormatError(path + ": " + e.what());
  }
}

}  // namespace

Camera Camera::from_file(const std::string& path) {
  auto dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext == "json") {
    detail::Json j = detail::read_json_file(path);
    if (j.is_object() && j.contains("camera")) return from_json_block(j["camera"], path, "camera");
    return from_json_block(j, path, "");
  }
  if (ext == "yaml" || ext == "yml" || ext == "xml") return from_filestorage(path);
  throw FormatError(path + ": unknown calibration format (expected .json, .yaml, .yml or .xml)");
}

}  // namespace linktrack
