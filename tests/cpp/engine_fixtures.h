// Random scenes for the template-engine tests: closed meshes with creases and
// smooth parts, poses in front of a camera, and distance images with edges
// near the meshes' outlines.
#pragma once

#include <memory>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/mesh.h"
#include "linktrack/pose.h"

namespace linktrack::test {

// A closed mesh: a jittered UV sphere, a box or a cylinder (random sizes), ~50-100 mm.
Mesh random_mesh(std::mt19937& rng);
Mesh uv_sphere(float radius, int rings, int sectors);
Mesh cylinder(float radius, float length, int sides);

// An arm of `n` random links (meshes in memory, a chain).
Arm random_arm(std::mt19937& rng, int n);
// A chain of `n` equal cylinders (radius 12 mm) of `length_m`, joint points
// at their ends on the link's z axis, every joint limited to max_bend_deg.
Arm cylinder_chain(int n, float length_m, double max_bend_deg);

// T_cam_link poses looking at the link from 0.25-0.6 m.
Pose random_pose_in_view(std::mt19937& rng);
// A small random perturbation of T (up to `deg` degrees and `mm` millimetres).
Pose perturb(std::mt19937& rng, const Pose& T, double deg, double mm);

Camera test_camera(int width = 640, int height = 480, double f = 500.0);

// Distance transform (CV_32F) of an edge image with `clutter` random lines and
// the outlines of the given samples (pixels) drawn in.
cv::Mat distance_of_points(const std::vector<Eigen::Vector2f>& points, int width, int height, std::mt19937& rng,
                           int clutter = 30);

}  // namespace linktrack::test
