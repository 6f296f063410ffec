// The camera rig (method step 5): the ring the camera runs on, and the
// setting that keeps the arm's main part in view, suggested every frame.
#pragma once

#include <vector>

#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/pose.h"

namespace linktrack {

// Geometry of the camera rig (step 5): the camera runs on a ring of
// `ring_radius_m` around the body's vertical axis (world z) at height
// `ring_height_m`, and pitches within [pitch_min_deg, pitch_max_deg].
struct RigParams {
  double ring_radius_m = 0.36;
  double ring_height_m = -0.12;
  double pitch_min_deg = -10.0, pitch_max_deg = 80.0;
};

// The rig setting that keeps the arm's main part in view (step 5).
struct RigSuggestion {
  double ring_angle_deg = 0, pitch_deg = 0;
  double in_view_fraction = 0;  // of the arm's joint points, seen from the suggested pose
};
RigSuggestion suggest_rig(const Arm& arm, const std::vector<Pose>& T_world_link, const Camera& camera,
                          const RigParams& rig, double current_ring_angle_deg);

}  // namespace linktrack
