// Rigid poses. A pose T_a_b (Eigen::Isometry3d) maps coordinates in frame b
// into frame a: p_a = T_a_b * p_b. The few conversions every file format
// needs live here: TUM lines (tx ty tz qx qy qz qw), 4x4 matrices, and
// distances between poses.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <string>

namespace linktrack {

using Pose = Eigen::Isometry3d;

// From a translation and a unit quaternion in TUM order (qx qy qz qw).
// The quaternion is normalised; a zero quaternion is a FormatError naming `where`.
Pose pose_from_tum(const std::array<double, 7>& t_q, const std::string& where);
// To tx ty tz qx qy qz qw, with qw >= 0.
std::array<double, 7> pose_to_tum(const Pose& T);

// From a 4x4 matrix. The rotation block must be orthonormal within `tol`
// (then it is re-orthonormalised) and the last row must be 0 0 0 1;
// otherwise a FormatError naming `where`.
Pose pose_from_matrix(const Eigen::Matrix4d& M, const std::string& where, double tol = 1e-4);

// Angle of the rotation between two poses, radians.
double rotation_angle(const Pose& a, const Pose& b);
// Distance between the origins of two poses, metres.
double translation_distance(const Pose& a, const Pose& b);

// The smallest rotation taking unit vector `from` onto unit vector `to`.
Eigen::Matrix3d rotation_between(const Eigen::Vector3d& from, const Eigen::Vector3d& to);

// The rigid motion that turns by R about the point p (x -> R (x - p) + p).
Pose rotation_about(const Eigen::Matrix3d& R, const Eigen::Vector3d& p);

// The rotation nearest R for R within round-off of one (products of many
// rotations drift; the drift compounds along a chain of filled links).
Eigen::Matrix3d renormalized(const Eigen::Matrix3d& R);

// Rotation from an axis-angle vector (so(3) exponential map) and back.
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w);
Eigen::Vector3d log_so3(const Eigen::Matrix3d& R);

}  // namespace linktrack
