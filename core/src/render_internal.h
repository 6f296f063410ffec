// Internals of the renderer (render.h) shared by its two implementations:
// the device path (render.cpp, shaders/render_*.comp) and the C++ reference
// (cpu/render_cpu.cpp). Both follow the same steps, in the same float
// operations, so that they agree to the bit wherever the device's arithmetic
// is IEEE (lavapipe's is):
//   1. setup, per triangle: transform the three vertices into the camera frame,
//      clip against the near plane (0, 1 or 2 triangles), project onto each
//      sample grid, snap to kSubpixelScale, orient and bound;
//   2. rasterise: for each sample in the bounds, exact 64-bit edge functions
//      with the top-left rule; at a covered sample, depth from the plane of
//      1/z of the (unsnapped) triangle; keep the smallest depth, ties to the
//      lowest triangle index;
//   3. shade each covered sample, average each pixel's samples over the
//      background, and read depth and label at the pixel-centre grid.
// Every division on that path is written as a reciprocal followed by a
// product: that is what a Vulkan driver may compile `a / b` into, so both do it.
// Shading (normalize, pow) is only held to a few grey levels.
//
// The GPU mirrors at the end match shaders/common/render.glsl.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/camera.h"
#include "linktrack/mesh.h"
#include "linktrack/render.h"

namespace linktrack::render_detail {

constexpr float kNearZ = 0.01f;          // metres; nearer geometry is clipped away
constexpr int kSubpixelBits = 8;          // vertices snap to 1/256 of a sample
constexpr int kSubpixelScale = 1 << kSubpixelBits;
// A triangle with a projected vertex beyond +-2^21 samples is dropped (|x/z|
// above 2^21 / (s fx): thousands for any real camera, reached only by geometry
// within a hair of the near plane far off axis). It keeps every edge-function
// term within 32 bits and their products within 64.
constexpr float kGuardBandSamples = 2097152.f;
constexpr uint32_t kNoTriangle = 0xFFFFFFFFu;
constexpr int kMaxSupersample = 8;

// One grid of samples, one sample at each integer point: the camera's K for
// the pixel-centre grid, K' = [[s fx, s skew, s(cx+0.5)-0.5], [0, s fy, s(cy+0.5)-0.5]]
// for the supersampled one.
struct SampleGrid {
  float fx = 0, fy = 0, skew = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};
SampleGrid sample_grid(const Camera& camera, int supersample);

// All meshes in one table, as uploaded to the device.
struct SceneGeometry {
  size_t num_meshes = 0;
  std::vector<Eigen::Vector3f> vertices;        // mesh frames, meshes concatenated
  std::vector<std::array<uint32_t, 3>> triangles;  // indices into vertices
  std::vector<Eigen::Vector3f> normals;         // per triangle, mesh frame
  std::vector<uint32_t> triangle_mesh;          // mesh index per triangle
};
SceneGeometry pack_meshes(const std::vector<std::shared_ptr<const Mesh>>& meshes);

// A pose in float, as both paths use it: p_cam = R p + t, row-major R.
struct PoseF {
  float R[9];
  float t[3];
};
std::vector<PoseF> poses_to_float(const std::vector<Pose>& T_cam_mesh);

// What render() and render_depth_labels() run after the inputs are checked.
class Backend {
 public:
  virtual ~Backend() = default;
  virtual const std::string& name() const = 0;
  // background_bgr: empty or CV_8UC3 of the camera's size (checked).
  virtual RenderOutput render(const std::vector<PoseF>& poses, const std::vector<Material>& materials,
                              const Light& light, const cv::Mat& background_bgr) = 0;
  virtual RenderOutput render_depth_labels(const std::vector<PoseF>& poses) = 0;
};

std::unique_ptr<Backend> make_cpu_backend(const Camera& camera, SceneGeometry scene, int supersample);
std::unique_ptr<Backend> make_vulkan_backend(const Camera& camera, const SceneGeometry& scene,
                                             int supersample, const std::string& device);

// --- C++ mirrors of the structs in shaders/common/render.glsl (std430) and of
// the push-constant blocks of shaders/render_*.comp ---------------------------

struct GpuGrid {  // SampleGrid plus its samples per pixel side
  float fx, fy, skew, cx, cy;
  int32_t width, height;
  int32_t samples_per_pixel;
};
static_assert(sizeof(GpuGrid) == 32, "GpuGrid must match GridParams in render.glsl");

struct alignas(16) GpuTriangle {
  uint32_t v[3];
  uint32_t mesh;
  float normal[4];  // mesh frame, w unused
};
static_assert(sizeof(GpuTriangle) == 32, "GpuTriangle must match render.glsl");

struct alignas(16) GpuPose {
  float rows[3][4];  // [R | t], row-major
};
static_assert(sizeof(GpuPose) == 48, "GpuPose must match render.glsl");

struct alignas(16) GpuMaterial {
  float albedo_specular[4];  // RGB albedo, specular
  float shininess[4];        // shininess, unused x3
};
static_assert(sizeof(GpuMaterial) == 32, "GpuMaterial must match render.glsl");

struct alignas(16) GpuRasterTriangle {
  int32_t xy01[4];     // snapped v0.x v0.y v1.x v1.y (1/256 sample)
  int32_t xy2_id[4];   // v2.x v2.y, triangle index, top-left bit per edge
  int32_t bounds[4];   // samples min x, min y, max x, max y (inclusive)
  float plane[4];      // 1/z = A (x - cx) + B (y - cy) + C: A, B, C, unused
  float range[4];      // min, max of 1/z over the vertices, unused x2
};
static_assert(sizeof(GpuRasterTriangle) == 80, "GpuRasterTriangle must match render.glsl");

// Push constants; grid 0 is the pixel-centre grid, grid 1 the supersampled one.
struct GpuSetupPush {
  GpuGrid grid[2];
  uint32_t num_triangles, num_grids, piece_capacity, band_capacity;
  uint32_t band_shift[2];  // bands of 2^shift rows per grid
  uint32_t pad0, pad1;
};
static_assert(sizeof(GpuSetupPush) == 96, "GpuSetupPush must match render_setup.comp");

struct GpuRasterPush {
  GpuGrid grid;
  uint32_t grid_index, piece_capacity, band_capacity, band_shift;
  uint32_t tiles_x, pad0, pad1, pad2;
};
static_assert(sizeof(GpuRasterPush) == 64, "GpuRasterPush must match render_raster.comp");

struct GpuShadePush {
  GpuGrid samples;         // the grid that holds the colour samples
  float light_ambient[4];  // light position (camera frame), ambient
  float light_color[4];    // RGB, unused
  uint32_t width, height, supersample, pad;
};
static_assert(sizeof(GpuShadePush) == 80, "GpuShadePush must match render_shade.comp");

// The counters buffer (render.glsl): pieces and bands listed per grid, tiles listed.
constexpr uint32_t kCountPieces = 0, kCountBands = 2, kCountTiles = 4, kNumCounters = 8;
constexpr int kTilePixels = 8;
// Workgroups of the passes that loop over lists: at least this many, to share
// the work out among a CPU's threads or a GPU's cores.
constexpr uint32_t kListWorkgroups = 64;
// lavapipe stops an invocation's loops after 65535 iterations in all; the
// dispatches are sized to stay under this.
constexpr uint32_t kLoopBudget = 60000;
// Largest grid side (samples): keeps a band of one row within kLoopBudget.
constexpr int kMaxGridSide = 16384;

}  // namespace linktrack::render_detail
