#include "linktrack/pose.h"

#include <cmath>

#include "linktrack/error.h"

namespace linktrack {

Pose pose_from_tum(const std::array<double, 7>& v, const std::string& where) {
  for (double x : v)
    if (!std::isfinite(x)) throw FormatError(where + ": pose has a non-finite number");
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // Eigen takes w first
  double n = q.norm();
  if (n < 1e-9) throw FormatError(where + ": quaternion is zero");
  q.coeffs() /= n;
  Pose T = Pose::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return T;
}

std::array<double, 7> pose_to_tum(const Pose& T) {
  Eigen::Quaterniond q(T.rotation());
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d t = T.translation();
  return {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
}

Pose pose_from_matrix(const Eigen::Matrix4d& M, const std::string& where, double tol) {
  if (!M.allFinite()) throw FormatError(where + ": matrix has a non-finite number");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    throw FormatError(where + ": last row must be [0, 0, 0, 1]");
  Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > tol || R.determinant() < 0)
    throw FormatError(where + ": rotation block is not a rotation (orthonormality error " +
                      std::to_string(err) + ", determinant " + std::to_string(R.determinant()) + ")");
  Pose T = Pose::Identity();
  T.linear() = renormalized(R);
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

double rotation_angle(const Pose& a, const Pose& b) {
  Eigen::AngleAxisd aa(a.rotation().transpose() * b.rotation());
  return std::abs(aa.angle());
}

double translation_distance(const Pose& a, const Pose& b) {
  return (a.translation() - b.translation()).norm();
}

Pose rotation_about(const Eigen::Matrix3d& R, const Eigen::Vector3d& p) {
  Pose turn = Pose::Identity();
  turn.linear() = R;
  turn.translation() = p - R * p;
  return turn;
}

Eigen::Matrix3d rotation_between(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  return Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  double theta = w.norm();
  if (theta < 1e-12) {
    Eigen::Matrix3d W;
    W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
    return Eigen::Matrix3d::Identity() + W;
  }
  return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
}

Eigen::Matrix3d renormalized(const Eigen::Matrix3d& R) {
  return Eigen::Quaterniond(R).normalized().toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& R) {
  Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

}  // namespace linktrack
