#include "linktrack/rig.h"

#include <cmath>

namespace linktrack {

RigSuggestion suggest_rig(const Arm& arm, const std::vector<Pose>& T_world_link, const Camera& camera,
                          const RigParams& rig, double current_ring_angle_deg) {
  // The arm's main part: its joint points (proximal and distal of every link).
  std::vector<Eigen::Vector3d> pts;
  for (int l = 0; l < arm.num_links(); ++l) {
    pts.push_back(T_world_link[l] * arm.links()[l].proximal);
    pts.push_back(T_world_link[l] * arm.links()[l].distal);
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : pts) centre += p;
  centre /= static_cast<double>(pts.size());
  // The arm's horizontal sway: seen side-on, its bend shows best, so the
  // ring angle is perpendicular to it, on the side nearer the current angle.
  Eigen::Vector2d sway = (centre - pts.front()).head<2>();
  double angle = current_ring_angle_deg;
  if (sway.norm() > 1e-3) {
    const double a = std::atan2(sway.y(), sway.x()) * 180.0 / M_PI;
    double best = a + 90.0, alt = a - 90.0;
    auto wrap = [](double d) { return std::remainder(d, 360.0); };
    if (std::abs(wrap(alt - current_ring_angle_deg)) < std::abs(wrap(best - current_ring_angle_deg))) best = alt;
    angle = wrap(best);
  }
  const double rad = angle * M_PI / 180.0;
  const Eigen::Vector3d cam(rig.ring_radius_m * std::cos(rad), rig.ring_radius_m * std::sin(rad), rig.ring_height_m);
  // Pitch: the angle below the horizon that centres the arm (positive = down).
  const Eigen::Vector3d to = centre - cam;
  double pitch = std::atan2(-to.z(), to.head<2>().norm()) * 180.0 / M_PI;
  pitch = std::clamp(pitch, rig.pitch_min_deg, rig.pitch_max_deg);
  // How much of the arm that camera sees (looking at the centre at that pitch).
  const Eigen::Vector3d horiz = Eigen::Vector3d(-cam.x(), -cam.y(), 0).normalized();
  const double pr = pitch * M_PI / 180.0;
  const Eigen::Vector3d z = (std::cos(pr) * horiz - std::sin(pr) * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d x = z.cross(-Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  int inside = 0;
  for (const auto& p : pts) {
    const Eigen::Vector3d d = p - cam;
    const Eigen::Vector2d px = camera.project_pinhole({d.dot(x), d.dot(y), d.dot(z)});
    inside += px.allFinite() && px.x() >= 0 && px.y() >= 0 && px.x() < camera.width() && px.y() < camera.height();
  }
  RigSuggestion s;
  s.ring_angle_deg = angle;
  s.pitch_deg = pitch;
  s.in_view_fraction = pts.empty() ? 0 : static_cast<double>(inside) / pts.size();
  return s;
}

}  // namespace linktrack
