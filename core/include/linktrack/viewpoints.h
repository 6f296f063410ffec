// Virtual viewpoints (method step 6): N pose hypotheses of a link relative to
// the camera on a latitude/longitude grid around its predicted pose. A
// virtual camera (a, b) is the real camera rotated about a pivot by latitude
// a*delta (about the camera's x axis) and longitude b*delta (about its y
// axis); seen from it, the link sits at T_virtual_link, which is the
// hypothesis: the link rotated about the pivot by the inverse rotation.
#pragma once

#include <vector>

#include "linktrack/arm.h"
#include "linktrack/pose.h"

namespace linktrack {

enum class Pivot { MeshCentre, Proximal };

struct ViewpointGrid {
  int A = 7;               // latitude steps each side: a in [-A, A]
  int B = 7;               // longitude steps each side: b in [-B, B]
  double delta_deg = 1.0;  // grid step
  Pivot pivot = Pivot::MeshCentre;

  int size() const { return (2 * A + 1) * (2 * B + 1); }
  // Index of hypothesis (a, b); the centre (0, 0) is the predicted pose itself.
  int index(int a, int b) const { return (a + A) * (2 * B + 1) + (b + B); }
};

// The pivot in the link frame: the mesh's bounding-box centre or the proximal joint.
Eigen::Vector3d grid_pivot(const Link& link, Pivot pivot);

// Hypotheses T_cam_link, ordered by ViewpointGrid::index.
std::vector<Pose> viewpoint_hypotheses(const Pose& T_cam_link_predicted, const Eigen::Vector3d& pivot_link,
                                       const ViewpointGrid& grid);

// Re-acquisition hypotheses for a link whose pose was only guessed (filled
// while out of view): its axis anywhere in its joint's cone, whatever the
// guess. The axis directions sit on rings of bend 0, step, 2 step, ... up to
// max_bend_deg about parent_axis (unit, the frame of T_cam_link), each ring
// split so that neighbours are about step_deg apart; each hypothesis is the
// guess turned about its proximal point by the smallest rotation onto that
// axis (its roll carried over). The first hypothesis is the guess itself.
std::vector<Pose> joint_cone_hypotheses(const Pose& T_cam_link, const Link& link, const Eigen::Vector3d& parent_axis,
                                        double max_bend_deg, double step_deg);

// The same for a link of an arm with typed joints: the values of its joint
// group (the dofs `group`, Kinematics::group_dofs) on a grid within their
// limits and within max_deg of where they are (angles step_deg apart; a
// prismatic dof in ten steps over its range). The first is where they are (from q).
std::vector<Eigen::VectorXd> joint_group_grid(const Kinematics& kinematics, const std::vector<int>& group,
                                              const Eigen::VectorXd& q, double step_deg, double max_deg);

}  // namespace linktrack
