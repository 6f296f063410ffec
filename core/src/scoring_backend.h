// Internal: the two implementations behind TemplateEngine::score — the C++
// reference (cpu/score_cpu.cpp) and the Vulkan kernel (vk/score_vk.cpp).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "linktrack/template_engine.h"

namespace linktrack {

struct ScoringInput {
  const cv::Mat* distance = nullptr;                 // CV_32F, continuous
  const std::vector<std::vector<PoseF>>* hypotheses = nullptr;
  const OcclusionImage* occlusion = nullptr;         // may be null
  const cv::Mat* direction = nullptr;                // CV_32FC2, continuous; null: no orientation test
  float orientation_cos2 = 0.f;                      // along_edge()'s threshold
  PinholeF camera{};
  float spacing_px = 3.f, near_m = 0.01f, inlier_px = 8.f, occlusion_margin_m = 0.004f;
  int min_inliers = 15;
  int max_hypotheses = 0;
  // Nonzero: names this call's images; a backend that holds the images of
  // the same id from an earlier call need not copy them again.
  uint64_t images_id = 0;
};

class ScoringBackend {
 public:
  virtual ~ScoringBackend() = default;
  virtual const std::string& name() const = 0;
  virtual bool on_device() const = 0;
  // The Vulkan device's type ("discrete", "integrated", "cpu" for lavapipe, ...); "reference" for the C++ path.
  virtual std::string device_type() const = 0;
  // Fills samples/inliers/mean_distance/score/best and the timings of `out`,
  // already sized for num_links x max_hypotheses.
  virtual void score(const ScoringInput& in, ScoreResult& out) = 0;
};

// The tables are shared with the engine (which stays movable; the backends keep them alive).
using SharedTables = std::shared_ptr<const std::vector<ContourTable>>;
std::unique_ptr<ScoringBackend> make_cpu_backend(SharedTables tables, int threads);
std::unique_ptr<ScoringBackend> make_vulkan_backend(SharedTables tables,
                                                    const std::string& device);

// One template's counts, as both paths compute them.
struct TemplateCounts {
  uint32_t samples = 0, inliers = 0;
  float sum = 0.f;  // sum of inlier distances
};

// The per-template score and mean from the counts (same float formula as the shader).
inline float truncated_score(const TemplateCounts& c, float inlier_px) {
  if (c.samples == 0) return inlier_px;
  return (c.sum + inlier_px * static_cast<float>(c.samples - c.inliers)) / static_cast<float>(c.samples);
}
inline float mean_inlier_distance(const TemplateCounts& c, float inlier_px) {
  return c.inliers ? c.sum / static_cast<float>(c.inliers) : inlier_px;
}

// The best template of each link from filled scores (the reference of engine_best.comp).
void select_best(ScoreResult& r, const std::vector<int>& hypotheses_per_link, int min_inliers);

}  // namespace linktrack
