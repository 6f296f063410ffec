// The renderer: input checks shared by both paths, and the device path, a
// compute rasteriser recorded into one submission per call:
//   fill      depth = +inf, ids = none, counters = 0, labels = -1, colour = black
//             (or the background, copied in by the host)
//   setup     render_setup.comp, per mesh triangle: lists each grid's
//             triangles and their bands of rows
//   raster    render_raster.comp, per grid, over the bands: kMode 0 nearest
//             depth per sample (and lists the 8x8-pixel tiles with coverage),
//             then kMode 1 lowest triangle index at that depth
//   shade     render_shade.comp over the listed tiles: colour, labels
// Two sample grids: grid 0 at the pixel centres (depth, labels), grid 1
// supersampled (colour) when s > 1; with s = 1 grid 0 serves both.
// Meshes are uploaded at construction; a call uploads poses, materials and
// the background, and reads back colour, depth and labels.
#include "linktrack/render.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "linktrack/error.h"
#include "linktrack/spv/render_raster.spv.h"
#include "linktrack/spv/render_setup.spv.h"
#include "linktrack/spv/render_shade.spv.h"
#include "linktrack/vk/buffer.h"
#include "linktrack/vk/commands.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/pipeline.h"
#include "render_internal.h"

namespace linktrack {

namespace render_detail {

SampleGrid sample_grid(const Camera& camera, int s) {
  const Eigen::Matrix3d& K = camera.K();
  SampleGrid g;
  g.fx = static_cast<float>(s * K(0, 0));
  g.fy = static_cast<float>(s * K(1, 1));
  g.skew = static_cast<float>(s * K(0, 1));
  g.cx = static_cast<float>(s * (K(0, 2) + 0.5) - 0.5);
  g.cy = static_cast<float>(s * (K(1, 2) + 0.5) - 0.5);
  g.width = camera.width() * s;
  g.height = camera.height() * s;
  return g;
}

SceneGeometry pack_meshes(const std::vector<std::shared_ptr<const Mesh>>& meshes) {
  SceneGeometry scene;
  scene.num_meshes = meshes.size();
  for (size_t m = 0; m < meshes.size(); ++m) {
    const Mesh& mesh = *meshes[m];
    const uint32_t first = static_cast<uint32_t>(scene.vertices.size());
    scene.vertices.insert(scene.vertices.end(), mesh.vertices().begin(), mesh.vertices().end());
    for (const Triangle& t : mesh.triangles()) {
      scene.triangles.push_back({first + static_cast<uint32_t>(t.v[0]), first + static_cast<uint32_t>(t.v[1]),
                                 first + static_cast<uint32_t>(t.v[2])});
      scene.normals.push_back(t.normal);
      scene.triangle_mesh.push_back(static_cast<uint32_t>(m));
    }
  }
  return scene;
}

std::vector<PoseF> poses_to_float(const std::vector<Pose>& T_cam_mesh) {
  std::vector<PoseF> out(T_cam_mesh.size());
  for (size_t i = 0; i < T_cam_mesh.size(); ++i) {
    const Pose& T = T_cam_mesh[i];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) out[i].R[3 * r + c] = static_cast<float>(T.linear()(r, c));
      out[i].t[r] = static_cast<float>(T.translation()(r));
    }
  }
  return out;
}

namespace {


constexpr uint32_t kPositiveInfinityBits = 0x7F800000u;
constexpr uint32_t kOpaqueBlack = 0xFF000000u;  // BGRA8

uint32_t ceil_div(size_t a, size_t b) { return static_cast<uint32_t>((a + b - 1) / b); }

// One sample grid: its parameters, per-sample buffers and raster pipelines.
struct GridPasses {
  GpuGrid params{};
  uint32_t band_shift = 0;            // bands of 2^band_shift rows
  uint32_t bands_per_invocation = 1;  // keeps an invocation within kLoopBudget
  vk::Buffer depth, ids;
  vk::ComputePipeline nearest_depth, nearest_id;  // kMode 0, 1
};

class VulkanBackend final : public Backend {
 public:
  VulkanBackend(const Camera& camera, const SceneGeometry& scene, int s, const std::string& device)
      : ctx_(context_options(device)), name_(ctx_.info().name), s_(s), width_(camera.width()),
        height_(camera.height()), num_grids_(s > 1 ? 2 : 1),
        num_triangles_(static_cast<uint32_t>(scene.triangles.size())), num_meshes_(scene.num_meshes) {
    pixels_ = static_cast<size_t>(width_) * height_;
    tiles_x_ = ceil_div(width_, kTilePixels);
    num_tiles_ = static_cast<size_t>(tiles_x_) * ceil_div(height_, kTilePixels);

    std::vector<float> vertices(4 * scene.vertices.size(), 0.f);
    for (size_t i = 0; i < scene.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) vertices[4 * i + k] = scene.vertices[i][k];
    std::vector<GpuTriangle> triangles(num_triangles_);
    for (size_t t = 0; t < num_triangles_; ++t) {
      GpuTriangle& g = triangles[t];
      for (int k = 0; k < 3; ++k) g.v[k] = scene.triangles[t][k], g.normal[k] = scene.normals[t][k];
      g.mesh = scene.triangle_mesh[t];
      g.normal[3] = 0.f;
    }
    vertices_ = vk::Buffer(ctx_, vertices.size() * sizeof(float));
    vertices_.copy_from_cpu(vertices);
    triangles_ = vk::Buffer(ctx_, triangles.size() * sizeof(GpuTriangle));
    triangles_.copy_from_cpu(triangles);
    poses_ = vk::Buffer(ctx_, num_meshes_ * sizeof(GpuPose));
    materials_ = vk::Buffer(ctx_, num_meshes_ * sizeof(GpuMaterial));
    piece_capacity_ = 2 * num_triangles_;  // a clipped triangle makes two
    pieces_ = vk::Buffer(ctx_, num_grids_ * static_cast<size_t>(piece_capacity_) * sizeof(GpuRasterTriangle));
    band_capacity_ = std::max<uint32_t>(1024, 4 * num_triangles_);  // grows when a frame needs more
    bands_ = vk::Buffer(ctx_, num_grids_ * static_cast<size_t>(band_capacity_) * 2 * sizeof(uint32_t));
    normals_ = vk::Buffer(ctx_, static_cast<size_t>(num_triangles_) * 4 * sizeof(float));
    counters_ = vk::Buffer(ctx_, kNumCounters * sizeof(uint32_t));
    tiles_ = vk::Buffer(ctx_, num_tiles_ * sizeof(uint32_t));
    tile_list_ = vk::Buffer(ctx_, num_tiles_ * sizeof(uint32_t));
    color_ = vk::Buffer(ctx_, pixels_ * sizeof(uint32_t));
    labels_ = vk::Buffer(ctx_, pixels_ * sizeof(int32_t));

    setup_ = vk::ComputePipeline(ctx_, kRenderSetupSpv, sizeof kRenderSetupSpv, 7, sizeof(GpuSetupPush),
                                 "render_setup");
    setup_.bind(0, vertices_);
    setup_.bind(1, triangles_);
    setup_.bind(2, poses_);
    setup_.bind(3, pieces_);
    setup_.bind(4, normals_);
    setup_.bind(5, bands_);
    setup_.bind(6, counters_);
    for (int g = 0; g < num_grids_; ++g) {
      GridPasses& p = grids_[g];
      p.params = gpu_grid(sample_grid(camera, g == 0 ? 1 : s_), g == 0 ? 1 : s_);
      // Bands of up to 8 rows (a divisor of a tile's 8 * spp rows), as many
      // rows as keep a band's loop iterations within budget.
      const uint32_t per_row = static_cast<uint32_t>(p.params.width) + 8, fixed = tiles_x_ + 8;
      p.band_shift = 3;
      while (p.band_shift > 0 && (per_row << p.band_shift) + fixed > kLoopBudget) --p.band_shift;
      p.bands_per_invocation = std::max<uint32_t>(1, kLoopBudget / ((per_row << p.band_shift) + fixed));
      const size_t samples = static_cast<size_t>(p.params.width) * p.params.height;
      p.depth = vk::Buffer(ctx_, samples * sizeof(uint32_t));
      p.ids = vk::Buffer(ctx_, samples * sizeof(uint32_t));
      p.nearest_depth = raster_pipeline(0, p);
      p.nearest_id = raster_pipeline(1, p);
    }
    // With s = 1 the pixel-centre grid holds the colour samples too.
    const GridPasses& colour = grids_[num_grids_ - 1];
    for (int color = 0; color < 2; ++color) {
      vk::ComputePipeline& p = shade_[color];
      p = vk::ComputePipeline(ctx_, kRenderShadeSpv, sizeof kRenderShadeSpv, 10, sizeof(GpuShadePush),
                              color ? "render_shade" : "render_shade (labels)",
                              {{0, static_cast<uint32_t>(color)}});
      p.bind(0, colour.depth);
      p.bind(1, colour.ids);
      p.bind(2, grids_[0].ids);
      p.bind(3, normals_);
      p.bind(4, triangles_);
      p.bind(5, materials_);
      p.bind(6, color_);
      p.bind(7, labels_);
      p.bind(8, tile_list_);
      p.bind(9, counters_);
    }
    cmd_ = vk::CommandBuffer(ctx_);
  }

  const std::string& name() const override { return name_; }

  RenderOutput render(const std::vector<PoseF>& poses, const std::vector<Material>& materials,
                      const Light& light, const cv::Mat& background_bgr) override {
    upload_poses(poses);
    std::vector<GpuMaterial> mats(materials.size());
    for (size_t i = 0; i < materials.size(); ++i) {
      const Material& m = materials[i];
      mats[i] = {{m.albedo.x(), m.albedo.y(), m.albedo.z(), m.specular}, {m.shininess, 0.f, 0.f, 0.f}};
    }
    materials_.copy_from_cpu(mats);
    cv::Mat background;  // the colour buffer starts as the background; shading blends covered pixels into it
    if (!background_bgr.empty()) cv::cvtColor(background_bgr, background, cv::COLOR_BGR2BGRA);
    GpuShadePush shade{};
    shade.samples = grids_[num_grids_ - 1].params;
    for (int k = 0; k < 3; ++k) {
      shade.light_ambient[k] = light.position_cam[k];
      shade.light_color[k] = light.color[k];
    }
    shade.light_ambient[3] = light.ambient;
    shade.supersample = static_cast<uint32_t>(s_);
    run(num_grids_, &background, shade, true);

    RenderOutput out = read_depth_labels();
    cv::Mat bgra(height_, width_, CV_8UC4);
    color_.copy_to_cpu(bgra.data, bgra.total() * bgra.elemSize());
    cv::cvtColor(bgra, out.color, cv::COLOR_BGRA2BGR);
    return out;
  }

  RenderOutput render_depth_labels(const std::vector<PoseF>& poses) override {
    upload_poses(poses);
    GpuShadePush shade{};
    shade.samples = grids_[0].params;
    shade.supersample = 1;
    run(1, nullptr, shade, false);
    return read_depth_labels();
  }

 private:
  static vk::ContextOptions context_options(const std::string& device) {
    vk::ContextOptions o;
    o.device_name = device;
    return o;
  }

  static GpuGrid gpu_grid(const SampleGrid& g, int samples_per_pixel) {
    return {g.fx, g.fy, g.skew, g.cx, g.cy, g.width, g.height, samples_per_pixel};
  }

  vk::ComputePipeline raster_pipeline(uint32_t mode, const GridPasses& grid) {
    vk::ComputePipeline p(ctx_, kRenderRasterSpv, sizeof kRenderRasterSpv, 7, sizeof(GpuRasterPush),
                          mode ? "render_raster (ids)" : "render_raster (depth)", {{0, mode}});
    p.bind(0, pieces_);
    p.bind(1, bands_);
    p.bind(2, counters_);
    p.bind(3, grid.depth);
    p.bind(4, grid.ids);
    p.bind(5, tiles_);
    p.bind(6, tile_list_);
    return p;
  }

  void upload_poses(const std::vector<PoseF>& poses) {
    std::vector<GpuPose> gpu(poses.size());
    for (size_t i = 0; i < poses.size(); ++i)
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) gpu[i].rows[r][c] = poses[i].R[3 * r + c];
        gpu[i].rows[r][3] = poses[i].t[r];
      }
    poses_.copy_from_cpu(gpu);
  }

  // Records every pass for `num_grids` grids into one submission and runs it.
  // A frame whose bands overflowed the list (counted, not stored) grows the
  // list and runs again: it happens when triangles come much closer than before.
  // background_bgra: for colour, the background (empty: black); null: no colour.
  void run(int num_grids, const cv::Mat* background_bgra, GpuShadePush& shade, bool color) {
    for (;;) {
      const bool clear_color = background_bgra && background_bgra->empty();
      if (background_bgra && !clear_color)
        color_.copy_from_cpu(background_bgra->data, background_bgra->total() * background_bgra->elemSize());
      cmd_.begin();
      for (int g = 0; g < num_grids; ++g) {
        cmd_.fill(grids_[g].depth, kPositiveInfinityBits);
        cmd_.fill(grids_[g].ids, kNoTriangle);
      }
      cmd_.fill(counters_, 0u);
      cmd_.fill(tiles_, 0u);
      cmd_.fill(labels_, 0xFFFFFFFFu);  // -1
      if (clear_color) cmd_.fill(color_, kOpaqueBlack);
      cmd_.barrier();
      record_setup(num_grids);
      cmd_.barrier();
      record_raster(num_grids);
      record_shade(shade, color);
      cmd_.submit_and_wait();
      uint32_t counts[kNumCounters];
      counters_.copy_to_cpu(counts, sizeof counts);
      const uint32_t needed = std::max(counts[kCountBands], num_grids > 1 ? counts[kCountBands + 1] : 0u);
      if (needed <= band_capacity_) return;
      band_capacity_ = needed + needed / 2;
      bands_ = vk::Buffer(ctx_, num_grids_ * static_cast<size_t>(band_capacity_) * 2 * sizeof(uint32_t));
      setup_.bind(5, bands_);
      for (int g = 0; g < num_grids_; ++g) {
        grids_[g].nearest_depth.bind(1, bands_);
        grids_[g].nearest_id.bind(1, bands_);
      }
    }
  }

  void record_setup(int num_grids) {
    GpuSetupPush setup{};
    for (int g = 0; g < 2; ++g) {
      setup.grid[g] = grids_[std::min(g, num_grids_ - 1)].params;
      setup.band_shift[g] = grids_[std::min(g, num_grids_ - 1)].band_shift;
    }
    setup.num_triangles = num_triangles_;
    setup.num_grids = static_cast<uint32_t>(num_grids);
    setup.piece_capacity = piece_capacity_;
    setup.band_capacity = band_capacity_;
    cmd_.dispatch(setup_, ceil_div(num_triangles_, 64), 1, 1, &setup, sizeof setup);
  }

  // Both raster passes of `num_grids` grids. The dispatch covers the whole
  // band list with at most bands_per_invocation bands per invocation, however
  // many bands this frame has.
  void record_raster(int num_grids) {
    for (int pass = 0; pass < 2; ++pass) {
      for (int g = 0; g < num_grids; ++g) {
        const GridPasses& p = grids_[g];
        GpuRasterPush raster{};
        raster.grid = p.params;
        raster.grid_index = static_cast<uint32_t>(g);
        raster.piece_capacity = piece_capacity_;
        raster.band_capacity = band_capacity_;
        raster.band_shift = p.band_shift;
        raster.tiles_x = tiles_x_;
        const uint32_t groups =
            std::max(kListWorkgroups, ceil_div(band_capacity_, 64 * size_t(p.bands_per_invocation)));
        cmd_.dispatch(pass == 0 ? p.nearest_depth : p.nearest_id, groups, 1, 1, &raster, sizeof raster);
      }
      cmd_.barrier();
    }
  }

  void record_shade(GpuShadePush& shade, bool color) {
    shade.width = static_cast<uint32_t>(width_);
    shade.height = static_cast<uint32_t>(height_);
    const size_t per_tile = shade.supersample * (shade.supersample + 1) + 2;  // loop iterations
    const uint32_t groups = std::max(kListWorkgroups, ceil_div(num_tiles_ * per_tile, kLoopBudget));
    cmd_.dispatch(shade_[color ? 1 : 0], groups, 1, 1, &shade, sizeof shade);
  }

  RenderOutput read_depth_labels() {
    RenderOutput out;
    out.depth.create(height_, width_, CV_32F);
    out.label.create(height_, width_, CV_32S);
    grids_[0].depth.copy_to_cpu(out.depth.data, pixels_ * sizeof(float));  // +inf bits where empty
    labels_.copy_to_cpu(out.label.data, pixels_ * sizeof(int32_t));
    return out;
  }

  // The context first: it must outlive everything made from it.
  vk::Context ctx_;
  std::string name_;
  int s_, width_, height_, num_grids_;
  uint32_t num_triangles_, piece_capacity_ = 0, band_capacity_ = 0, tiles_x_ = 0;
  size_t num_meshes_, pixels_ = 0, num_tiles_ = 0;
  vk::Buffer vertices_, triangles_, poses_, materials_, pieces_, bands_, normals_;
  vk::Buffer counters_, tiles_, tile_list_, color_, labels_;
  GridPasses grids_[2];  // 0: pixel centres, 1: supersampled (s > 1)
  vk::ComputePipeline setup_, shade_[2];  // shade_[1] colour and labels, shade_[0] labels only
  vk::CommandBuffer cmd_;
};

}  // namespace

std::unique_ptr<Backend> make_vulkan_backend(const Camera& camera, const SceneGeometry& scene,
                                             int supersample, const std::string& device) {
  return std::make_unique<VulkanBackend>(camera, scene, supersample, device);
}

}  // namespace render_detail

// --- Renderer: checks, then the chosen backend -------------------------------

namespace {

bool finite(const Eigen::Vector3f& v) { return v.allFinite(); }

std::string size_text(const cv::Mat& m) {
  return cv::typeToString(m.type()) + " " + std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

void check_count(size_t got, size_t want, const char* what, const char* unit) {
  if (got != want)
    throw FormatError(std::string("Renderer::render: ") + what + ": expected " + std::to_string(want) + " " +
                      unit + " (one per mesh), got " + std::to_string(got));
}

void check_poses(const std::vector<Pose>& T, size_t meshes, const char* fn) {
  if (T.size() != meshes)
    throw FormatError(std::string("Renderer::") + fn + ": T_cam_mesh: expected " + std::to_string(meshes) +
                      " poses (one per mesh), got " + std::to_string(T.size()));
  for (size_t i = 0; i < T.size(); ++i)
    if (!T[i].matrix().allFinite())
      throw FormatError(std::string("Renderer::") + fn + ": T_cam_mesh[" + std::to_string(i) +
                        "] has a non-finite entry");
}

}  // namespace

Renderer::Renderer(const Camera& camera, std::vector<std::shared_ptr<const Mesh>> meshes,
                   const std::string& device, int supersample)
    : camera_(camera), meshes_(std::move(meshes)), supersample_(supersample) {
  if (camera_.width() <= 0 || camera_.height() <= 0)
    throw FormatError("Renderer: camera: expected a positive image size, got " + std::to_string(camera_.width()) +
                      "x" + std::to_string(camera_.height()));
  if (supersample < 1 || supersample > render_detail::kMaxSupersample)
    throw FormatError("Renderer: supersample: expected 1.." + std::to_string(render_detail::kMaxSupersample) +
                      ", got " + std::to_string(supersample));
  if (std::max(camera_.width(), camera_.height()) * supersample > render_detail::kMaxGridSide)
    throw FormatError("Renderer: a " + std::to_string(camera_.width()) + "x" + std::to_string(camera_.height()) +
                      " camera with supersample " + std::to_string(supersample) + " makes more than " +
                      std::to_string(render_detail::kMaxGridSide) + " samples per side; use a smaller supersample");
  size_t triangles = 0;
  for (size_t i = 0; i < meshes_.size(); ++i) {
    if (!meshes_[i]) throw FormatError("Renderer: meshes[" + std::to_string(i) + "] is null");
    triangles += meshes_[i]->triangles().size();
  }
  if (triangles >= (1u << 30))
    throw FormatError("Renderer: meshes: " + std::to_string(triangles) + " triangles in all, at most 2^30 supported");
  render_detail::SceneGeometry scene = render_detail::pack_meshes(meshes_);
  if (device == "cpu")
    backend_ = render_detail::make_cpu_backend(camera_, std::move(scene), supersample_);
  else
    backend_ = render_detail::make_vulkan_backend(camera_, scene, supersample_, device);
}

Renderer::~Renderer() = default;
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;

const std::string& Renderer::device_name() const { return backend_->name(); }

RenderOutput Renderer::render(const std::vector<Pose>& T_cam_mesh, const std::vector<Material>& materials,
                              const Light& light, const cv::Mat& background_bgr) {
  check_poses(T_cam_mesh, meshes_.size(), "render");
  check_count(materials.size(), meshes_.size(), "materials", "materials");
  for (size_t i = 0; i < materials.size(); ++i) {
    const Material& m = materials[i];
    const std::string where = "Renderer::render: materials[" + std::to_string(i) + "]";
    if (!finite(m.albedo) || m.albedo.minCoeff() < 0.f)
      throw FormatError(where + ".albedo: expected finite RGB values >= 0");
    if (!std::isfinite(m.specular) || m.specular < 0.f)
      throw FormatError(where + ".specular: expected a finite number >= 0, got " + std::to_string(m.specular));
    if (!std::isfinite(m.shininess) || m.shininess < 0.f)
      throw FormatError(where + ".shininess: expected a finite number >= 0, got " + std::to_string(m.shininess));
  }
  if (!finite(light.position_cam)) throw FormatError("Renderer::render: light.position_cam: expected finite numbers");
  if (!finite(light.color) || light.color.minCoeff() < 0.f)
    throw FormatError("Renderer::render: light.color: expected finite RGB values >= 0");
  if (!std::isfinite(light.ambient) || light.ambient < 0.f)
    throw FormatError("Renderer::render: light.ambient: expected a finite number >= 0, got " +
                      std::to_string(light.ambient));
  cv::Mat background = background_bgr;
  if (!background.empty()) {
    if (background.type() != CV_8UC3 || background.cols != camera_.width() || background.rows != camera_.height())
      throw FormatError("Renderer::render: background: expected an empty image or a CV_8UC3 BGR image of " +
                        std::to_string(camera_.width()) + "x" + std::to_string(camera_.height()) + ", got " +
                        size_text(background));
    if (!background.isContinuous()) background = background.clone();
  }
  return backend_->render(render_detail::poses_to_float(T_cam_mesh), materials, light, background);
}

RenderOutput Renderer::render_depth_labels(const std::vector<Pose>& T_cam_mesh) {
  check_poses(T_cam_mesh, meshes_.size(), "render_depth_labels");
  return backend_->render_depth_labels(render_detail::poses_to_float(T_cam_mesh));
}

}  // namespace linktrack
