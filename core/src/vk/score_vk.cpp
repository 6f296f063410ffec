// The device path of the template engine: segment tables uploaded once; per
// call the hypotheses, the distance image (and optionally the occlusion
// image) are uploaded, engine_score.comp and engine_best.comp run in one
// submission, and the per-template results come back in one read.
#include <algorithm>
#include <chrono>
#include <cstring>

#include "linktrack/error.h"
#include "linktrack/spv/engine_best.spv.h"
#include "linktrack/spv/engine_score.spv.h"
#include "linktrack/vk/buffer.h"
#include "linktrack/vk/commands.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/pipeline.h"
#include "scoring_backend.h"
#include "vk/engine_structs.h"

namespace linktrack {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

class VulkanBackend : public ScoringBackend {
 public:
  VulkanBackend(const std::vector<ContourTable>& tables, const std::string& device)
      : ctx_(vk::ContextOptions{device}) {
    name_ = ctx_.info().name;
    std::vector<PackedSegment> all;
    std::vector<uint32_t> offsets, adjacency;
    for (const ContourTable& t : tables) {
      vk::LinkInfoGpu li{};
      li.seg_begin = static_cast<uint32_t>(all.size());
      li.seg_count = static_cast<uint32_t>(t.segments.size());
      li.vert_begin = static_cast<uint32_t>(offsets.size());
      li.adj_begin = static_cast<uint32_t>(adjacency.size());
      li.words = t.words();
      max_words_ = std::max(max_words_, li.words);
      link_tables_.push_back(li);
      all.insert(all.end(), t.segments.begin(), t.segments.end());
      offsets.insert(offsets.end(), t.vertex_offsets.begin(), t.vertex_offsets.end());
      adjacency.insert(adjacency.end(), t.vertex_segments.begin(), t.vertex_segments.end());
    }
    segments_ = vk::Buffer(ctx_, all.size() * sizeof(PackedSegment));
    segments_.copy_from_cpu(all);
    vertex_offsets_ = vk::Buffer(ctx_, offsets.size() * sizeof(uint32_t));
    vertex_offsets_.copy_from_cpu(offsets);
    vertex_segments_ = vk::Buffer(ctx_, adjacency.size() * sizeof(uint32_t));
    vertex_segments_.copy_from_cpu(adjacency);
    dummy_ = vk::Buffer(ctx_, 16);
    score_ = vk::ComputePipeline(ctx_, kEngineScoreSpv, sizeof kEngineScoreSpv, 10, sizeof(vk::ScorePushGpu),
                                 "engine_score");
    best_ = vk::ComputePipeline(ctx_, kEngineBestSpv, sizeof kEngineBestSpv, 3, sizeof(vk::ScorePushGpu),
                                "engine_best");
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
    std::vector<vk::LinkInfoGpu> info = link_tables_;
    size_t n_hyp = 0;
    for (uint32_t l = 0; l < n_links; ++l) {
      info[l].hyp_begin = static_cast<uint32_t>(n_hyp);
      info[l].hyp_count = static_cast<uint32_t>(hyps[l].size());
      n_hyp += hyps[l].size();
    }
    const size_t n_results = static_cast<size_t>(n_links) * stride;
    const size_t image_bytes = static_cast<size_t>(W) * H * sizeof(float);
    links_.reserve(ctx_, info.size() * sizeof(vk::LinkInfoGpu));
    hyps_.reserve(ctx_, n_hyp * sizeof(PoseF));
    distance_.reserve(ctx_, image_bytes);
    results_.reserve(ctx_, n_results * sizeof(vk::TemplateResultGpu));
    best_buf_.reserve(ctx_, n_links * sizeof(int32_t));
    scratch_.reserve(ctx_, n_hyp * 2 * max_words_ * sizeof(uint32_t));
    links_.copy_from_cpu(info);
    size_t off = 0;
    for (const auto& h : hyps) {
      hyps_.copy_from_cpu(h.data(), h.size() * sizeof(PoseF), off);
      off += h.size() * sizeof(PoseF);
    }
    distance_.copy_from_cpu(in.distance->ptr<float>(), image_bytes);
    const bool occ = in.occlusion != nullptr;
    if (occ) {
      occ_depth_.reserve(ctx_, image_bytes);
      occ_label_.reserve(ctx_, image_bytes);
      occ_depth_.copy_from_cpu(in.occlusion->depth.ptr<float>(), image_bytes);
      occ_label_.copy_from_cpu(in.occlusion->label.ptr<int>(), image_bytes);
    }
    out.timings.upload_ms = ms_since(t_start);

    // --- dispatch: scoring, then each link's best, in one submission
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
    score_.bind(0, segments_);
    score_.bind(1, links_);
    score_.bind(2, hyps_);
    score_.bind(3, distance_);
    score_.bind(4, occ ? occ_depth_ : dummy_);
    score_.bind(5, occ ? occ_label_ : dummy_);
    score_.bind(6, results_);
    score_.bind(7, vertex_offsets_);
    score_.bind(8, vertex_segments_);
    score_.bind(9, scratch_);
    best_.bind(0, links_);
    best_.bind(1, results_);
    best_.bind(2, best_buf_);
    cmd_.begin();
    cmd_.dispatch(score_, (stride + 31) / 32, n_links, 1, &pc, sizeof pc);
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
  std::vector<vk::LinkInfoGpu> link_tables_;  // per link, hypothesis fields filled per call
  uint32_t max_words_ = 1;
  vk::Buffer segments_, vertex_offsets_, vertex_segments_;
  vk::Buffer links_, hyps_, distance_, occ_depth_, occ_label_, results_, best_buf_, scratch_, dummy_;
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
