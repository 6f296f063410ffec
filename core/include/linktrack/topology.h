// Topology filling (method step 14): poses for the links the image did not
// give (occluded, outside the image, lost) from the links it did give, the
// joints and their limits.
//
//   std::vector<Pose> poses = ...;        // tracked links hold their step-13 pose
//   fill_topology(arm, tracked, previous_poses, poses);
//   // every link now has a pose; known links are untouched
//
// The rule, for every maximal group of unknown links hanging from a final
// link (known, or filled already) or from the mount:
//  - its first link's proximal point goes to the parent's distal point (the
//    mount, arm.base_world(), for the base link);
//  - when known links follow further along (a run of unknown links between
//    known ones), the group's joint points are solved together: the axes of
//    the links that lead to known links move so that each run's last distal
//    point meets the next known link's proximal point, each axis inside its
//    parent's joint cone (max_bend_deg) and, where it can, inside the known
//    link's cone. Each iteration is a damped minimum-norm Gauss-Newton step
//    on the gaps (the smallest change of the start posture's shape), or,
//    when that step does not help, a FABRIK backward/forward pass pair (far
//    targets, saturated cones). The start is the free-end posture below. Where
//    the group branches, FABRIK aims a link with several targets at their
//    mean (the centroid rule of multi-end FABRIK);
//  - where no known link follows (the free end, or a branch without one),
//    each link keeps its predicted bend relative to its parent: its axis in
//    the parent's frame is that of `predicted`, carried by the parent's new
//    pose;
//  - the roll about each solved link's own axis comes from `predicted`: its
//    rotation is the minimal rotation from its start axis (the predicted
//    pose re-attached as above) onto the solved axis, applied to the start
//    rotation.
// Link frames need not sit at the mesh centre: everything uses the links'
// proximal and distal points in link coordinates.
#pragma once

#include <vector>

#include "linktrack/arm.h"
#include "linktrack/pose.h"

namespace linktrack {

struct FillParams {
  int iterations = 20;        // solver iterations at most (each a Gauss-Newton step or a FABRIK pass pair)
  double tolerance_m = 1e-5;  // stop when every target is reached within this
};

// known, predicted, T_world_link: one entry per link (FormatError otherwise).
// T_world_link[i] is read for known links and written for the others.
void fill_topology(const Arm& arm, const std::vector<bool>& known, const std::vector<Pose>& predicted,
                   std::vector<Pose>& T_world_link, const FillParams& params = {});

// Per joint (indexed like arm.joints()): |distal_parent - proximal_child| in
// the world, metres, and the angle between the parent's and the child's
// axes, degrees. FormatError when T_world_link does not hold one pose per link.
std::vector<double> joint_gaps(const Arm& arm, const std::vector<Pose>& T_world_link);
std::vector<double> joint_bends_deg(const Arm& arm, const std::vector<Pose>& T_world_link);
// |proximal_base - arm.base_world()|, metres.
double mount_gap(const Arm& arm, const std::vector<Pose>& T_world_link);

// Turns every link whose bend exceeds its joint's max_bend_deg back onto
// the limit by the minimal rotation about its proximal point, together with
// everything that hangs from it (so no joint gap and no other bend
// changes); parents first. Returns how many links were turned.
int enforce_joint_limits(const Arm& arm, std::vector<Pose>& T_world_link);

}  // namespace linktrack
