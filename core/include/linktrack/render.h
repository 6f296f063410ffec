// A shaded triangle renderer for the arm's meshes: colour (Blinn-Phong, one
// point light plus ambient, supersampled, composited over a background),
// depth and the index of the mesh seen at every pixel. Used by the synthetic
// sequence generator (colour) and by the template engine (depth + link label
// images for occlusion tests).
//
// Two implementations behind one class: a compute-shader rasteriser on the
// project's Vulkan layer, and a plain C++ reference (device "cpu") that does
// the same computation; tests hold them to each other (on lavapipe they agree
// to the bit; elsewhere within the budgets of tests/cpp/render_test.cpp).
//
// Conventions (the shared sequence format's pinhole model):
//  - camera frame x right, y down, z forward; pixel (0,0) is the centre of the
//    top-left pixel; u = fx*x/z + skew*y/z + cx, v = fy*y/z + cy with the
//    camera's K. The camera's distortion is ignored: the renderer draws the
//    ideal pinhole image (undistort real images before comparing).
//  - a pixel (or sample) is covered when its centre lies inside the projected
//    triangle; edges follow a top-left fill rule, so a shared edge is drawn
//    exactly once. Vertices are snapped to 1/256 of a sample first (the same
//    sub-pixel precision as graphics hardware), so coverage is exact integer
//    arithmetic and identical on every device.
//  - supersampling s: sample (a,b) of pixel (i,j) sits at u = j + (a+0.5)/s - 0.5,
//    v = i + (b+0.5)/s - 0.5; the pixel's colour is the mean of its s*s samples
//    (a sample that no triangle covers takes the background).
//  - depth is camera-frame z, interpolated perspective-correctly (1/z linear in
//    the image, from the triangle's own plane, so snapping does not move it);
//    geometry nearer than z = 0.01 m (the near plane) is clipped away.
//  - both faces of a triangle are drawn (meshes may be open); a face seen from
//    behind is shaded with its normal flipped towards the viewer. Normals are the
//    mesh's face normals (flat shading).
//  - nearest surface wins; equal depths go to the lower triangle index (meshes
//    in order, triangles in mesh order), so results are deterministic.
//
// Shading of a sample at camera-frame point p with unit normal n (towards the
// viewer), V = -p/|p|, L = (light - p)/|light - p|, H = (L+V)/|L+V|, RGB:
//   c = albedo * ambient + light.color * (albedo * max(n.L, 0) + specular * max(n.H, 0)^shininess)
// (the specular term only where n.L > 0), clamped to [0,1]; no distance falloff.
// Colours in Material and Light are RGB; images (cv::Mat) are BGR.
//
// A Renderer is not thread-safe: use one per thread.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/camera.h"
#include "linktrack/mesh.h"
#include "linktrack/pose.h"

namespace linktrack {

struct Material {
  Eigen::Vector3f albedo{0.7f, 0.7f, 0.7f};  // RGB, 0..1
  float specular = 0.3f;
  float shininess = 32.f;
};

struct Light {
  Eigen::Vector3f position_cam{0.f, -0.3f, 0.f};  // point light, camera frame, metres
  Eigen::Vector3f color{1.f, 1.f, 1.f};           // RGB
  float ambient = 0.25f;
};

struct RenderOutput {
  cv::Mat color;  // CV_8UC3 BGR, the camera's size (empty for render_depth_labels)
  cv::Mat depth;  // CV_32F camera-frame z in metres of the nearest surface at the pixel centre, +inf where empty
  cv::Mat label;  // CV_32S index of the mesh seen at the pixel centre, -1 where empty
};

namespace render_detail {
class Backend;
}

class Renderer {
 public:
  // device: "" = the default Vulkan device (vk::ContextOptions device_name), a
  // device name (case-insensitive part of it), or "cpu" = the C++ reference.
  // Meshes are uploaded once here. supersample: 1..8 samples per pixel side.
  // FormatError on a null mesh, a camera without size or a bad supersample;
  // DeviceError when the Vulkan device cannot be had.
  Renderer(const Camera& camera, std::vector<std::shared_ptr<const Mesh>> meshes,
           const std::string& device = "", int supersample = 2);
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // "cpu", or the Vulkan device's name.
  const std::string& device_name() const;
  const Camera& camera() const { return camera_; }
  int supersample() const { return supersample_; }
  int num_meshes() const { return static_cast<int>(meshes_.size()); }

  // T_cam_mesh[i]: pose of mesh i in the camera frame; one Material per mesh.
  // Background: BGR CV_8UC3 of the camera's size, or empty for black.
  // FormatError (naming the argument) on a count or size that does not match,
  // or non-finite numbers.
  RenderOutput render(const std::vector<Pose>& T_cam_mesh, const std::vector<Material>& materials,
                      const Light& light, const cv::Mat& background_bgr = cv::Mat());
  // Depth and label only, one sample at each pixel centre, no shading: the
  // occlusion image. Same depth and label as render() gives.
  RenderOutput render_depth_labels(const std::vector<Pose>& T_cam_mesh);

 private:
  Camera camera_;
  std::vector<std::shared_ptr<const Mesh>> meshes_;
  int supersample_ = 2;
  std::unique_ptr<render_detail::Backend> backend_;
};

}  // namespace linktrack
