// A pinhole camera with OpenCV distortion (k1 k2 p1 p2 k3 [k4 k5 k6 ...]).
// Pixel (0,0) is the centre of the top-left pixel; camera axes x right,
// y down, z forward. Loads the `camera` block of sequence.json, an OpenCV
// FileStorage calibration (YAML/XML: camera_matrix, distortion_coefficients,
// image_width, image_height) and a ROS camera_info YAML.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace linktrack {

class Camera {
 public:
  // Largest image side accepted (pixels): beyond any camera, and small
  // enough that width x height images fit in memory.
  static constexpr int kMaxImageSide = 1 << 15;

  Camera() = default;
  // FormatError (naming `where`) on a K that is not a pinhole matrix, a
  // non-positive size or non-finite numbers.
  Camera(const Eigen::Matrix3d& K, std::vector<double> dist, int width, int height,
         const std::string& where = "camera");

  // .json: a sequence.json (its `camera` block) or a bare camera object;
  // .yaml/.yml/.xml: OpenCV calibration or ROS camera_info.
  static Camera from_file(const std::string& path);

  const Eigen::Matrix3d& K() const { return K_; }
  const std::vector<double>& dist() const { return dist_; }
  int width() const { return width_; }
  int height() const { return height_; }
  double fx() const { return K_(0, 0); }
  double fy() const { return K_(1, 1); }
  double cx() const { return K_(0, 2); }
  double cy() const { return K_(1, 2); }
  bool has_distortion() const;

  // Camera-frame point to pixel, with distortion. Points with z <= 0 give NaN.
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam) const;
  // Camera-frame point to pixel with the pinhole model alone.
  Eigen::Vector2d project_pinhole(const Eigen::Vector3d& p_cam) const;
  // Distorted pixel to the pixel the ideal pinhole camera would see.
  Eigen::Vector2d undistort_pixel(const Eigen::Vector2d& px) const;
  // The same camera without distortion (what undistorted images obey).
  Camera undistorted() const;

  std::string to_string() const;

 private:
  Eigen::Matrix3d K_ = Eigen::Matrix3d::Identity();
  std::vector<double> dist_;
  int width_ = 0, height_ = 0;
};

}  // namespace linktrack
