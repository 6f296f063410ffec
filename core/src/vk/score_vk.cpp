// The device path of the template engine.
//
// At construction the segments' vertex pairs of all links go into a texel
// buffer. Per call the host bounds each link's camera centres and sorts its
// segments into certain contours, certain non-contours and uncertain ones
// (contour_bounds.h); uploaded are the uncertain ones' face planes, the
// per-word bounds, the vertices with adjacency lists that keep
// only the segments that can be contours in this call (the chain walk checks
// every entry at each step, and most of a mesh's edges are certainly not
// contours), the hypotheses (with their camera centres) and the distance
// image (and optionally the occlusion and edge-direction images);
// engine_score runs once for all links, engine_best once — one submission —
// and the per-template results come back in one read. (Classifying the
// uncertain segments inside engine_score, rather than in a kernel of its own
// dispatched chunk by chunk, saves lavapipe about 0.1 ms per dispatch.)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#include "linktrack/contour_bounds.h"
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

struct LinkTables {
  uint32_t seg_base;  // first entry in the segment buffer
  uint32_t seg_count, words;
  Eigen::Vector3f lo, hi;  // the box of the link's vertices (link frame)
};

// The image rows [first, last) that the samples of these hypotheses can
// fall on. A sample lies on the image of a contour segment between two
// vertices, so inside the image of the link's box, the convex hull of its
// projected corners while every corner is beyond the near plane (else: every
// row). Two rows of margin cover the kernel's float rounding.
std::pair<int, int> reachable_rows(const std::vector<std::vector<PoseF>>& hyps, const std::vector<LinkTables>& links,
                                   const PinholeF& cam, float near_m) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t l = 0; l < hyps.size(); ++l) {
    const LinkTables& o = links[l];
    for (const PoseF& T : hyps[l])
      for (int i = 0; i < 8; ++i) {
        const double x = i & 1 ? o.hi.x() : o.lo.x(), y = i & 2 ? o.hi.y() : o.lo.y(), z = i & 4 ? o.hi.z() : o.lo.z();
        const double cy = double(T.r[3]) * x + double(T.r[4]) * y + double(T.r[5]) * z + T.t[1];
        const double cz = double(T.r[6]) * x + double(T.r[7]) * y + double(T.r[8]) * z + T.t[2];
        if (!(cz >= near_m)) return {0, cam.height};
        const double v = cam.fy * (cy / cz) + cam.cy;
        lo = std::min(lo, v), hi = std::max(hi, v);
      }
  }
  if (!(lo <= hi)) return {0, 0};  // no hypotheses
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {0, cam.height};
  const int first = static_cast<int>(std::max(0.0, std::floor(lo) - 2));
  const int last = static_cast<int>(std::min<double>(cam.height, std::ceil(hi) + 3));
  return {std::min(first, cam.height), std::max(last, 0)};
}

class VulkanBackend : public ScoringBackend {
 public:
  VulkanBackend(SharedTables shared, const std::string& device)
      : ctx_(vk::ContextOptions{device}), tables_(std::move(shared)) {
    const std::vector<ContourTable>& tables = *tables_;
    name_ = ctx_.info().name;
    std::vector<uint32_t> segs;
    for (size_t l = 0; l < tables.size(); ++l) {
      const ContourTable& t = tables[l];
      if (t.vertices.size() >= 65535 || t.segments.size() > vk::kMaxSegments)
        throw DeviceError("link " + std::to_string(l) + ": the mesh has " + std::to_string(t.vertices.size()) +
                          " vertices and " + std::to_string(t.segments.size()) +
                          " edges; the device path takes up to 65534 vertices and 65535 edges per link "
                          "(decimate the mesh, or use device='cpu')");
      LinkTables o{};
      o.seg_count = static_cast<uint32_t>(t.segments.size());
      o.words = t.words();
      // Each call packs a vertex's adjacency as first entry (< 2^20: at most two per segment) | count << 20.
      for (size_t v = 0; v < t.vertices.size(); ++v) {
        const uint32_t count = t.vertex_offsets[v + 1] - t.vertex_offsets[v];
        if (count >= 4096)
          throw DeviceError("link " + std::to_string(l) + ": vertex " + std::to_string(v) + " meets " +
                            std::to_string(count) + " edges; the device path takes up to 4095 (use device='cpu')");
      }
      o.lo = o.hi = t.vertices.empty() ? Eigen::Vector3f::Zero() : t.vertices[0];
      for (const Eigen::Vector3f& v : t.vertices) o.lo = o.lo.cwiseMin(v), o.hi = o.hi.cwiseMax(v);
      o.seg_base = static_cast<uint32_t>(segs.size());
      for (const PackedSegment& s : t.segments) segs.push_back(s.v0 | ((s.v1 & kVertexMask) << 16));
      links_tables_.push_back(o);
      max_words_ = std::max(max_words_, o.words);
    }
    auto texel_table = [&](vk::Buffer& buffer, vk::BufferView& view, const void* data, size_t bytes, VkFormat f) {
      buffer = vk::Buffer(ctx_, bytes);
      buffer.copy_from_cpu(data, bytes);
      view = vk::BufferView(ctx_, buffer, f);
    };
    texel_table(segs_, segs_view_, segs.data(), segs.size() * sizeof(uint32_t), VK_FORMAT_R32_UINT);

    // Small workgroups on CPU devices keep both cores busy with few hypotheses.
    wg_ = ctx_.info().type == "cpu" ? std::max(1u, ctx_.info().subgroup_size) : 64u;
    using B = vk::Binding;
    const std::vector<B> score_bindings = {B::UniformTexelBuffer, B::UniformTexelBuffer, B::UniformTexelBuffer,
                                           B::StorageBuffer,      B::UniformTexelBuffer, B::UniformTexelBuffer,
                                           B::UniformTexelBuffer, B::UniformTexelBuffer, B::StorageBuffer,
                                           B::UniformTexelBuffer, B::StorageTexelBuffer, B::UniformTexelBuffer,
                                           B::UniformTexelBuffer};
    // Variants: occlusion test (bit 0) and orientation test (bit 1) compiled in or out.
    for (uint32_t v = 0; v < 4; ++v)
      score_[v] = vk::ComputePipeline(ctx_, kEngineScoreSpv, sizeof kEngineScoreSpv, score_bindings,
                                      sizeof(vk::ScorePushGpu),
                                      std::string("engine_score") + (v & 1 ? " (occlusion)" : "") +
                                          (v & 2 ? " (orientation)" : ""),
                                      {{0, v & 1}, {1, wg_}, {2, (v >> 1) & 1}});
    best_ = vk::ComputePipeline(ctx_, kEngineBestSpv, sizeof kEngineBestSpv, 3, sizeof(vk::ScorePushGpu),
                                "engine_best");
    for (auto& p : score_) p.bind(1, segs_view_);
    dummy_ = vk::Buffer(ctx_, 16);
    dummy_view_f_ = vk::BufferView(ctx_, dummy_, VK_FORMAT_R32_SFLOAT);
    dummy_view_i_ = vk::BufferView(ctx_, dummy_, VK_FORMAT_R32_SINT);
    dummy_view_rg_ = vk::BufferView(ctx_, dummy_, VK_FORMAT_R32G32_SFLOAT);
    cmd_ = vk::CommandBuffer(ctx_);
  }

  const std::string& name() const override { return name_; }
  bool on_device() const override { return true; }
  std::string device_type() const override { return ctx_.info().type; }

  void score(const ScoringInput& in, ScoreResult& out) override {
    const auto t_start = Clock::now();
    const auto& hyps = *in.hypotheses;
    const uint32_t n_links = static_cast<uint32_t>(hyps.size());
    const uint32_t stride = static_cast<uint32_t>(in.max_hypotheses);
    const int W = in.camera.width, H = in.camera.height;

    // --- upload
    std::vector<vk::LinkInfoGpu> info(n_links);
    std::vector<float> poses;
    std::vector<uint32_t> bounds;  // per word: certain contours, uncertain segments, first position, always short
    std::vector<float> planes;     // per uncertain segment: the planes of its two faces
    std::vector<float> verts;      // per vertex: position, its adjacency (first entry | count << 20)
    std::vector<uint32_t> adj;     // the adjacency lists: the segments at each vertex that can be contours
    uint32_t n_hyp = 0;
    for (uint32_t l = 0; l < n_links; ++l) {
      const LinkTables& o = links_tables_[l];
      const ContourTable& table = (*tables_)[l];
      for (const PoseF& T : hyps[l]) {
        const std::array<float, 3> c = camera_centre(T);
        poses.insert(poses.end(), {T.r[0], T.r[1], T.r[2], T.t[0], T.r[3], T.r[4], T.r[5], T.t[1], T.r[6], T.r[7],
                                   T.r[8], T.t[2], c[0], c[1], c[2], 0.f});
      }
      info[l] = {o.seg_count, n_hyp, static_cast<uint32_t>(hyps[l].size()), o.words,
                 static_cast<uint32_t>(verts.size() / 4), o.seg_base, static_cast<uint32_t>(adj.size()),
                 static_cast<uint32_t>(bounds.size() / 4), 0, 0, 0, 0};
      info[l].plane_base = static_cast<uint32_t>(planes.size() / 8);
      if (hyps[l].empty()) continue;  // skipped: its workgroups return before reading its tables
      const ContourBounds cb = contour_bounds(table, hyps[l], in.camera, in.spacing_px, in.near_m);
      const uint32_t adj_base = info[l].adj_base;
      for (size_t v = 0; v < table.vertices.size(); ++v) {
        const uint32_t first = static_cast<uint32_t>(adj.size()) - adj_base;
        for (uint32_t k = table.vertex_offsets[v]; k < table.vertex_offsets[v + 1]; ++k) {
          const uint32_t j = table.vertex_segments[k];
          if (((cb.contour[j >> 5] | cb.uncertain[j >> 5]) >> (j & 31)) & 1u) adj.push_back(j);
        }
        const uint32_t packed = first | (static_cast<uint32_t>(adj.size()) - adj_base - first) << 20;
        float packed_bits;
        std::memcpy(&packed_bits, &packed, 4);
        const Eigen::Vector3f& p = table.vertices[v];
        verts.insert(verts.end(), {p.x(), p.y(), p.z(), packed_bits});
      }
      n_hyp += static_cast<uint32_t>(hyps[l].size());
      for (uint32_t w = 0; w < o.words; ++w) bounds.insert(bounds.end(), {cb.contour[w], cb.uncertain[w], cb.first[w], cb.always_short[w]});
      info[l].crease_count = cb.crease_count;
      planes.resize(planes.size() + cb.list.size() * 8);
      float* dst = planes.data() + info[l].plane_base * 8;
      for (uint32_t i : cb.list) {
        const PackedSegment& s = table.segments[i];
        std::copy(s.n0, s.n0 + 3, dst);
        dst[3] = s.d0;
        std::copy(s.n1, s.n1 + 3, dst + 4);
        dst[7] = s.d1;
        dst += 8;
      }
    }
    if (planes.empty()) planes.resize(8, 0.f);  // a valid binding even with nothing to classify
    if (adj.empty()) adj.push_back(0);  // no segment can be a contour: still a valid binding
    const size_t n_results = static_cast<size_t>(n_links) * stride;
    const size_t image_bytes = static_cast<size_t>(W) * H * sizeof(float);
    links_.reserve(ctx_, info.size() * sizeof(vk::LinkInfoGpu));
    results_.reserve(ctx_, n_results * sizeof(vk::TemplateResultGpu));
    best_buf_.reserve(ctx_, n_links * sizeof(int32_t));
    reserve_view(poses_, poses_view_, poses.size() * sizeof(float), VK_FORMAT_R32G32B32A32_SFLOAT);
    reserve_view(bounds_, bounds_view_, bounds.size() * sizeof(uint32_t), VK_FORMAT_R32G32B32A32_UINT);
    reserve_view(verts_, verts_view_, verts.size() * sizeof(float), VK_FORMAT_R32G32B32A32_SFLOAT);
    reserve_view(adj_, adj_view_, adj.size() * sizeof(uint32_t), VK_FORMAT_R32_UINT);
    reserve_view(planes_, planes_view_, planes.size() * sizeof(float), VK_FORMAT_R32G32B32A32_SFLOAT);
    reserve_view(scratch_, scratch_view_, (size_t(n_hyp) + wg_ * n_links) * max_words_ * 4, VK_FORMAT_R32_UINT);
    links_.copy_from_cpu(info);
    poses_.copy_from_cpu(poses);
    bounds_.copy_from_cpu(bounds);
    verts_.copy_from_cpu(verts);
    adj_.copy_from_cpu(adj);
    planes_.copy_from_cpu(planes);
    // The images once per frame, and only the rows the samples can reach: a
    // call naming the images of the last one (the tracker's grid and its
    // re-acquisition) copies only the rows it needs beyond those held.
    // (Their size is the camera's, checked by the engine: a held buffer fits.)
    if (in.images_id == 0 || in.images_id != images_id_) held_ = {};
    images_id_ = in.images_id;
    const auto [row0, row1] = reachable_rows(hyps, links_tables_, in.camera, in.near_m);
    const size_t row_bytes = static_cast<size_t>(W) * sizeof(float);
    if (reserve_view(distance_, distance_view_, image_bytes, VK_FORMAT_R32_SFLOAT)) held_.distance = {};
    upload_rows(distance_, held_.distance, in.distance->ptr<uchar>(), row_bytes, row0, row1);
    const bool occ = in.occlusion != nullptr;
    if (occ) {
      const bool fresh = reserve_view(occ_depth_, occ_depth_view_, image_bytes, VK_FORMAT_R32_SFLOAT) |
                         reserve_view(occ_label_, occ_label_view_, image_bytes, VK_FORMAT_R32_SINT);
      if (fresh) held_.occlusion = {};
      Rows rows = held_.occlusion;
      upload_rows(occ_depth_, rows, in.occlusion->depth.ptr<uchar>(), row_bytes, row0, row1);
      upload_rows(occ_label_, held_.occlusion, in.occlusion->label.ptr<uchar>(), row_bytes, row0, row1);
    }
    const bool orient = in.direction != nullptr;
    if (orient) {
      if (reserve_view(direction_, direction_view_, 2 * image_bytes, VK_FORMAT_R32G32_SFLOAT)) held_.direction = {};
      upload_rows(direction_, held_.direction, in.direction->ptr<uchar>(), 2 * row_bytes, row0, row1);
    }
    out.timings.upload_rows = row1 - row0;
    out.timings.upload_ms = ms_since(t_start);

    // --- dispatch: scoring for all links, then each link's best; one submission
    const auto t_dispatch = Clock::now();
    vk::ComputePipeline& score = score_[(occ ? 1 : 0) + (orient ? 2 : 0)];
    score.bind(0, verts_view_);
    score.bind(2, adj_view_);
    score.bind(3, links_);
    score.bind(4, poses_view_);
    score.bind(5, distance_view_);
    score.bind(6, occ ? occ_depth_view_ : dummy_view_f_);
    score.bind(7, occ ? occ_label_view_ : dummy_view_i_);
    score.bind(12, orient ? direction_view_ : dummy_view_rg_);
    score.bind(8, results_);
    score.bind(9, planes_view_);
    score.bind(10, scratch_view_);
    score.bind(11, bounds_view_);
    best_.bind(0, links_);
    best_.bind(1, results_);
    best_.bind(2, best_buf_);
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
    pc.stride = stride;
    pc.min_inliers = in.min_inliers;
    pc.words = max_words_;
    pc.total_hyps = n_hyp;
    pc.orientation_cos2 = in.orientation_cos2;
    cmd_.begin();
    cmd_.dispatch(score, (stride + wg_ - 1) / wg_, n_links, 1, &pc, sizeof pc);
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
  // Grows a texel buffer and its view together; true when they are new.
  bool reserve_view(vk::Buffer& buffer, vk::BufferView& view, size_t bytes, VkFormat format) {
    if (buffer.valid() && buffer.size() >= bytes && view.valid()) return false;
    buffer = vk::Buffer(ctx_, bytes);
    view = vk::BufferView(ctx_, buffer, format);
    return true;
  }

  // The rows [first, last) of an image a buffer holds (first == last: none).
  struct Rows {
    int first = 0, last = 0;
  };
  // Copies rows [first, last) of `image` (rows of row_bytes, continuous) to
  // the same place in `buffer`, but for those it holds; the held rows stay
  // one run (a gap between is copied too).
  static void upload_rows(vk::Buffer& buffer, Rows& held, const uchar* image, size_t row_bytes, int first, int last) {
    if (first >= last) return;
    auto copy = [&](int a, int b) {
      if (a < b) buffer.copy_from_cpu(image + a * row_bytes, (b - a) * row_bytes, a * row_bytes);
    };
    if (held.first >= held.last) {
      copy(first, last);
      held = {first, last};
      return;
    }
    copy(first, held.first);
    copy(held.last, last);
    held = {std::min(first, held.first), std::max(last, held.last)};
  }

  vk::Context ctx_;
  std::string name_;
  uint64_t images_id_ = 0;  // the images the buffers hold (0: none named)
  struct {
    Rows distance, occlusion, direction;
  } held_;
  SharedTables tables_;  // the host decides per call which segments need classifying
  std::vector<LinkTables> links_tables_;
  uint32_t max_words_ = 1;
  uint32_t wg_ = 8;  // workgroup size of engine_score
  vk::Buffer verts_, segs_, adj_, planes_;
  vk::BufferView verts_view_, segs_view_, adj_view_;
  vk::Buffer links_, poses_, distance_, occ_depth_, occ_label_, results_, best_buf_, scratch_, bounds_, direction_, dummy_;
  vk::BufferView poses_view_, distance_view_, occ_depth_view_, occ_label_view_, planes_view_, scratch_view_, bounds_view_,
      direction_view_;
  vk::BufferView dummy_view_f_, dummy_view_i_, dummy_view_rg_;
  vk::ComputePipeline score_[4], best_;
  vk::CommandBuffer cmd_;
  std::vector<vk::TemplateResultGpu> results_host_;
};

}  // namespace

std::unique_ptr<ScoringBackend> make_vulkan_backend(SharedTables tables, const std::string& device) {
  return std::make_unique<VulkanBackend>(std::move(tables), device);
}

}  // namespace linktrack
