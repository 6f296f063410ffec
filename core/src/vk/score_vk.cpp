// The device path of the template engine. At construction each link's
// tables (face planes, vertices with their adjacency offsets, segments,
// adjacency lists) are packed into one buffer, each table at a 256-byte
// aligned offset and read through a dynamic uniform-buffer binding; per call
// the hypotheses and the distance image (and optionally the occlusion image)
// are uploaded, one engine_score dispatch per link and engine_best run in one
// submission, and the per-template results come back in one read.
#include <algorithm>
#include <chrono>
#include <cstring>

#include "linktrack/error.h"
#include "linktrack/spv/engine_best.spv.h"
#include "linktrack/spv/engine_score.spv.h"
#include "linktrack/vk/buffer.h"
#include "linktrack/vk/buffer_view.h"
#include "linktrack/vk/commands.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/pipeline.h"
#include "scoring_backend.h"
#include "vk/engine_structs.h"

namespace linktrack {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

constexpr size_t kAlign = 256;  // a multiple of every device's minUniformBufferOffsetAlignment
size_t align_up(size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }

// Where each of a link's four tables starts in the packed buffer.
struct TableOffsets {
  uint32_t faces, vertices, segments, adjacency;
};

class VulkanBackend : public ScoringBackend {
 public:
  VulkanBackend(const std::vector<ContourTable>& tables, const std::string& device)
      : ctx_(vk::ContextOptions{device}) {
    name_ = ctx_.info().name;
    if (ctx_.limits().maxUniformBufferRange < vk::kUniformWindow)
      throw DeviceError(name_ + ": uniform buffers of 64 KiB are needed, the device offers " +
                        std::to_string(ctx_.limits().maxUniformBufferRange) + " bytes");
    std::vector<char> packed;
    auto append = [&](const void* data, size_t bytes) {
      const size_t off = packed.size();
      packed.resize(align_up(off + bytes));
      std::memcpy(packed.data() + off, data, bytes);
      return static_cast<uint32_t>(off);
    };
    for (size_t l = 0; l < tables.size(); ++l) {
      const ContourTable& t = tables[l];
      const std::string what = "link " + std::to_string(l) + ": ";
      if (t.face_planes.size() > vk::kMaxFaces || t.vertices.size() > vk::kMaxVertices ||
          t.segments.size() > vk::kMaxSegments || t.vertex_segments.size() > vk::kMaxAdjacency)
        throw DeviceError(what + "the mesh has " + std::to_string(t.face_planes.size()) + " triangles, " +
                          std::to_string(t.vertices.size()) + " vertices and " + std::to_string(t.segments.size()) +
                          " edges; the device path takes up to 4096 triangles and 4095 vertices per link "
                          "(decimate the mesh, or use device='cpu')");
      TableOffsets o{};
      o.faces = append(t.face_planes.data(), t.face_planes.size() * sizeof(float) * 4);
      std::vector<float> verts;
      for (size_t v = 0; v <= t.vertices.size(); ++v) {
        const Eigen::Vector3f p = v < t.vertices.size() ? t.vertices[v] : Eigen::Vector3f::Zero();
        uint32_t adj = t.vertex_offsets[v];
        float adj_bits;
        std::memcpy(&adj_bits, &adj, 4);
        verts.insert(verts.end(), {p.x(), p.y(), p.z(), adj_bits});
      }
      o.vertices = append(verts.data(), verts.size() * sizeof(float));
      std::vector<uint32_t> segs;
      for (size_t i = 0; i < t.segments.size(); ++i) {
        const PackedSegment& s = t.segments[i];
        const bool crease = s.v1 & kSegmentCrease;
        segs.push_back(t.segment_faces[i][0] | (crease ? vk::kSegCrease : 0u) | (t.segment_faces[i][1] << 16));
        segs.push_back(s.v0 | ((s.v1 & kVertexMask) << 16));
      }
      o.segments = append(segs.data(), segs.size() * sizeof(uint32_t));
      std::vector<uint16_t> adj(t.vertex_segments.begin(), t.vertex_segments.end());
      o.adjacency = append(adj.data(), adj.size() * sizeof(uint16_t));
      offsets_.push_back(o);
      vk::LinkInfoGpu li{};
      li.seg_count = static_cast<uint32_t>(t.segments.size());
      li.words = t.words();
      max_words_ = std::max(max_words_, li.words);
      link_info_.push_back(li);
    }
    packed.resize(packed.size() + vk::kUniformWindow);  // every window stays inside the buffer
    tables_ = vk::Buffer(ctx_, packed.size());
    tables_.copy_from_cpu(packed.data(), packed.size());

    using B = vk::Binding;
    score_ = vk::ComputePipeline(ctx_, kEngineScoreSpv, sizeof kEngineScoreSpv,
                                 {B::UniformBufferDynamic, B::UniformBufferDynamic, B::UniformBufferDynamic,
                                  B::UniformBufferDynamic, B::StorageBuffer, B::StorageBuffer,
                                  B::UniformTexelBuffer, B::UniformTexelBuffer, B::UniformTexelBuffer,
                                  B::StorageBuffer, B::StorageTexelBuffer},
                                 sizeof(vk::ScorePushGpu), "engine_score");
    best_ = vk::ComputePipeline(ctx_, kEngineBestSpv, sizeof kEngineBestSpv, 3, sizeof(vk::ScorePushGpu),
                                "engine_best");
    for (uint32_t b = 0; b < 4; ++b) score_.bind(b, tables_, vk::kUniformWindow);
    dummy_ = vk::Buffer(ctx_, 16);
    dummy_view_f_ = vk::BufferView(ctx_, dummy_, VK_FORMAT_R32_SFLOAT);
    dummy_view_i_ = vk::BufferView(ctx_, dummy_, VK_FORMAT_R32_SINT);
    cmd_ = vk::CommandBuffer(ctx_);
  }

  const std::string& name() const override { return name_; }
  bool on_device() const override { return true; }

  void score(const ScoringInput& in, ScoreResult& out) override {
    const auto t_start = Clock::now();
    const auto& hyps = *in.hypotheses;
    const uint32_t n_links = static_cast<uint32_t>(hyps.size());
    const uint32_t stride = static_cast<uint32_t>(in.max_hypotheses);
    const int W = in.camera.width, H = in.camera.height;

    // --- upload
    std::vector<vk::LinkInfoGpu> info = link_info_;
    size_t n_hyp = 0;
    for (uint32_t l = 0; l < n_links; ++l) {
      info[l].hyp_begin = static_cast<uint32_t>(n_hyp);
      info[l].hyp_count = static_cast<uint32_t>(hyps[l].size());
      n_hyp += hyps[l].size();
    }
    const size_t n_results = static_cast<size_t>(n_links) * stride;
    const size_t image_bytes = static_cast<size_t>(W) * H * sizeof(float);
    const uint32_t groups = (stride + 31) / 32;
    // Three bit sets (contour, short, used) per lane of the dispatch, idle lanes included.
    const size_t scratch_bytes = static_cast<size_t>(n_links) * groups * 32 * 3 * max_words_ * sizeof(uint32_t);
    links_.reserve(ctx_, info.size() * sizeof(vk::LinkInfoGpu));
    hyps_.reserve(ctx_, n_hyp * sizeof(PoseF));
    results_.reserve(ctx_, n_results * sizeof(vk::TemplateResultGpu));
    best_buf_.reserve(ctx_, n_links * sizeof(int32_t));
    if (distance_.size() < image_bytes) {
      distance_ = vk::Buffer(ctx_, image_bytes);
      distance_view_ = vk::BufferView(ctx_, distance_, VK_FORMAT_R32_SFLOAT);
    }
    if (scratch_.size() < scratch_bytes) {
      scratch_ = vk::Buffer(ctx_, scratch_bytes);
      scratch_view_ = vk::BufferView(ctx_, scratch_, VK_FORMAT_R32_UINT);
    }
    links_.copy_from_cpu(info);
    size_t off = 0;
    for (const auto& h : hyps) {
      hyps_.copy_from_cpu(h.data(), h.size() * sizeof(PoseF), off);
      off += h.size() * sizeof(PoseF);
    }
    distance_.copy_from_cpu(in.distance->ptr<float>(), image_bytes);
    const bool occ = in.occlusion != nullptr;
    if (occ) {
      if (occ_depth_.size() < image_bytes) {
        occ_depth_ = vk::Buffer(ctx_, image_bytes);
        occ_label_ = vk::Buffer(ctx_, image_bytes);
        occ_depth_view_ = vk::BufferView(ctx_, occ_depth_, VK_FORMAT_R32_SFLOAT);
        occ_label_view_ = vk::BufferView(ctx_, occ_label_, VK_FORMAT_R32_SINT);
      }
      occ_depth_.copy_from_cpu(in.occlusion->depth.ptr<float>(), image_bytes);
      occ_label_.copy_from_cpu(in.occlusion->label.ptr<int>(), image_bytes);
    }
    out.timings.upload_ms = ms_since(t_start);

    // --- dispatch: one scoring dispatch per link, then each link's best, in one submission
    const auto t_dispatch = Clock::now();
    vk::ScorePushGpu pc{};
    pc.width = W;
    pc.height = H;
    pc.fx = in.camera.fx;
    pc.fy = in.camera.fy;
    pc.cx = in.camera.cx;
    pc.cy = in.camera.cy;
    pc.skew = in.camera.skew;
    pc.spacing_px = in.spacing_px;
    pc.near_m = in.near_m;
    pc.inlier_px = in.inlier_px;
    pc.occlusion_margin = in.occlusion_margin_m;
    pc.use_occlusion = occ ? 1 : 0;
    pc.stride = stride;
    pc.min_inliers = in.min_inliers;
    pc.scratch_words = max_words_;
    score_.bind(4, links_);
    score_.bind(5, hyps_);
    score_.bind(6, distance_view_);
    score_.bind(7, occ ? occ_depth_view_ : dummy_view_f_);
    score_.bind(8, occ ? occ_label_view_ : dummy_view_i_);
    score_.bind(9, results_);
    score_.bind(10, scratch_view_);
    best_.bind(0, links_);
    best_.bind(1, results_);
    best_.bind(2, best_buf_);
    cmd_.begin();
    for (uint32_t l = 0; l < n_links; ++l) {
      pc.link = l;
      const TableOffsets& o = offsets_[l];
      cmd_.dispatch(score_, groups, 1, 1, &pc, sizeof pc, {o.faces, o.vertices, o.segments, o.adjacency});
    }
    cmd_.barrier();
    cmd_.dispatch(best_, n_links, 1, 1, &pc, sizeof pc);
    cmd_.submit_and_wait();
    out.timings.dispatch_ms = ms_since(t_dispatch);

    // --- read back
    const auto t_read = Clock::now();
    results_host_.resize(n_results);
    results_.copy_to_cpu(results_host_.data(), n_results * sizeof(vk::TemplateResultGpu));
    out.best.resize(n_links);
    best_buf_.copy_to_cpu(out.best.data(), n_links * sizeof(int32_t));
    for (uint32_t l = 0; l < n_links; ++l)
      for (size_t h = 0; h < hyps[l].size(); ++h) {
        const size_t k = l * static_cast<size_t>(stride) + h;
        const vk::TemplateResultGpu& r = results_host_[k];
        TemplateCounts c{r.samples, r.inliers, r.sum};
        out.samples[k] = static_cast<int>(r.samples);
        out.inliers[k] = static_cast<int>(r.inliers);
        out.mean_distance[k] = mean_inlier_distance(c, in.inlier_px);
        out.score[k] = r.score;
      }
    out.timings.readback_ms = ms_since(t_read);
  }

 private:
  vk::Context ctx_;
  std::string name_;
  std::vector<TableOffsets> offsets_;
  std::vector<vk::LinkInfoGpu> link_info_;  // hypothesis fields filled per call
  uint32_t max_words_ = 1;
  vk::Buffer tables_;
  vk::Buffer links_, hyps_, distance_, occ_depth_, occ_label_, results_, best_buf_, scratch_, dummy_;
  vk::BufferView distance_view_, occ_depth_view_, occ_label_view_, scratch_view_, dummy_view_f_, dummy_view_i_;
  vk::ComputePipeline score_, best_;
  vk::CommandBuffer cmd_;
  std::vector<vk::TemplateResultGpu> results_host_;
};

}  // namespace

std::unique_ptr<ScoringBackend> make_vulkan_backend(const std::vector<ContourTable>& tables,
                                                    const std::string& device) {
  return std::make_unique<VulkanBackend>(tables, device);
}

}  // namespace linktrack
