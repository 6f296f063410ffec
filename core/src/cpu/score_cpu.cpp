// The C++ reference of the scoring kernel: for each template, the samples of
// sample_contours() looked up in the distance image, written for clarity.
// Templates are shared out over worker threads.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "scoring_backend.h"

namespace linktrack {

namespace {

TemplateCounts score_one(const ContourTable& table, const PoseF& T, const ScoringInput& in, int link,
                         ContourScratch& scratch) {
  TemplateCounts c;
  const int W = in.camera.width, H = in.camera.height;
  const float* dt = in.distance->ptr<float>();
  const float* occ_depth = in.occlusion ? in.occlusion->depth.ptr<float>() : nullptr;
  const int* occ_label = in.occlusion ? in.occlusion->label.ptr<int>() : nullptr;
  const cv::Vec2f* dir = in.direction ? in.direction->ptr<cv::Vec2f>() : nullptr;
  auto emit = [&](float u, float v, float z, float du, float dv) {
    if (!(u >= -0.5f && u < static_cast<float>(W) - 0.5f && v >= -0.5f && v < static_cast<float>(H) - 0.5f)) return;
    const int x = std::min(W - 1, static_cast<int>(std::floor(u + 0.5f)));
    const int y = std::min(H - 1, static_cast<int>(std::floor(v + 0.5f)));
    const int idx = y * W + x;
    if (occ_label) {
      const int lab = occ_label[idx];
      if (lab >= 0 && lab != link && occ_depth[idx] < z - in.occlusion_margin_m) return;  // hidden by another link
    }
    ++c.samples;
    const float d = dt[idx];
    if (d <= in.inlier_px && (!dir || along_edge(dir[idx][0], dir[idx][1], du, dv, in.orientation_cos2))) {
      ++c.inliers;
      c.sum += d;
    }
  };
  sample_contours(table, T, in.camera, in.spacing_px, in.near_m, scratch, emit, nullptr);
  return c;
}

class CpuBackend : public ScoringBackend {
 public:
  CpuBackend(SharedTables tables, int threads)
      : tables_(std::move(tables)), threads_(threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency())) {
    name_ = "cpu (C++ reference, " + std::to_string(threads_) + " thread" + (threads_ > 1 ? "s)" : ")");
  }
  const std::string& name() const override { return name_; }
  bool on_device() const override { return false; }
  std::string device_type() const override { return "reference"; }

  void score(const ScoringInput& in, ScoreResult& out) override {
    const auto t0 = std::chrono::steady_clock::now();
    const auto& hyps = *in.hypotheses;
    const int n_links = static_cast<int>(hyps.size());
    const int N = in.max_hypotheses;
    std::vector<std::pair<int, int>> work;
    for (int l = 0; l < n_links; ++l)
      for (int h = 0; h < static_cast<int>(hyps[l].size()); ++h) work.emplace_back(l, h);
    std::atomic<size_t> next{0};
    auto worker = [&] {
      ContourScratch scratch;
      for (;;) {
        const size_t i = next.fetch_add(16);
        if (i >= work.size()) return;
        for (size_t j = i; j < std::min(work.size(), i + 16); ++j) {
          const auto [l, h] = work[j];
          const TemplateCounts c = score_one((*tables_)[l], hyps[l][h], in, l, scratch);
          const size_t k = static_cast<size_t>(l) * N + h;
          out.samples[k] = static_cast<int>(c.samples);
          out.inliers[k] = static_cast<int>(c.inliers);
          out.mean_distance[k] = mean_inlier_distance(c, in.inlier_px);
          out.score[k] = truncated_score(c, in.inlier_px);
        }
      }
    };
    const int n_threads = std::min<int>(threads_, static_cast<int>((work.size() + 15) / 16));
    std::vector<std::thread> pool;
    for (int i = 1; i < n_threads; ++i) pool.emplace_back(worker);
    worker();
    for (auto& th : pool) th.join();
    std::vector<int> per_link(n_links);
    for (int l = 0; l < n_links; ++l) per_link[l] = static_cast<int>(hyps[l].size());
    select_best(out, per_link, in.min_inliers);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    out.timings.dispatch_ms = ms;
  }

 private:
  SharedTables tables_;
  int threads_;
  std::string name_;
};

}  // namespace

void select_best(ScoreResult& r, const std::vector<int>& per_link, int min_inliers) {
  r.best.assign(per_link.size(), -1);
  for (size_t l = 0; l < per_link.size(); ++l) {
    float best = 0.f;
    for (int h = 0; h < per_link[l]; ++h) {
      const size_t k = l * static_cast<size_t>(r.num_hypotheses) + h;
      if (r.inliers[k] < min_inliers) continue;
      if (r.best[l] < 0 || r.score[k] < best) best = r.score[k], r.best[l] = h;
    }
  }
}

std::unique_ptr<ScoringBackend> make_cpu_backend(SharedTables tables, int threads) {
  return std::make_unique<CpuBackend>(std::move(tables), threads);
}

}  // namespace linktrack
