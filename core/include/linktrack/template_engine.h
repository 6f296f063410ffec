// The template engine (method steps 6-10 and 12): for every link and every
// pose hypothesis T_cam_link, the link's visible contours are sampled into a
// template and scored against the image's distance transform (truncated
// chamfer). On a Vulkan device all links and all hypotheses are scored in one
// submission (shaders/engine_score.comp, then engine_best.comp picks each
// link's best template); device "cpu" runs the plain C++ reference.
//
//   TemplateEngine engine(arm, camera, {});            // default Vulkan device
//   ScoreResult r = engine.score(distance, hypotheses); // [link][h] T_cam_link
//   int h = r.best[link];                               // -1: no template won
//
// Scores per template: `samples` (samples inside the image and not hidden by
// another link), `inliers` (samples whose distance is at most inlier_px),
// `mean_distance` (mean over the inliers; inlier_px when there are none) and
// `score` (the truncated chamfer distance: mean of min(d, inlier_px) over the
// samples; inlier_px when there are none). A template with fewer than
// min_inliers inliers cannot win; the lowest score wins (ties: lowest index).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/contours.h"
#include "linktrack/pose.h"

namespace linktrack {

inline constexpr int kMaxOcclusionDownsample = 8;

struct EngineParams {
  ContourParams contour;
  double inlier_px = 8.0;  // L: samples farther than this from an edge are outliers
  int min_inliers = 15;    // M: fewer inliers and a template cannot win
  // Occlusion by the other links (step 7, beyond the patent): drop a sample
  // when the depth image of the arm at its predicted poses shows another link
  // in front of it by more than this margin.
  double occlusion_margin_m = 0.004;
  // The occlusion image is rendered at 1/occlusion_downsample of the camera's
  // resolution and enlarged (nearest): 2 renders a quarter of the pixels, at
  // the price of coarser occlusion edges (docs/measurements.md).
  int occlusion_downsample = 1;  // 1 to kMaxOcclusionDownsample
  // Oriented matching (beyond the patent): with an edge-direction image, a
  // sample is an inlier only when its contour runs within this angle of the
  // nearest edge's tangent (along_edge() in contours.h). Over texture most
  // pixels are near some edge, few near one of the right direction.
  double orientation_deg = 30.0;
  int threads = 0;  // CPU reference: worker threads (0 = all cores)
};

struct EngineTimings {
  double upload_ms = 0, dispatch_ms = 0, readback_ms = 0, total_ms = 0;
  // Device: the image rows the call's samples can reach (the box of each
  // link's mesh at its hypotheses), the only ones copied. 0 on the CPU.
  int upload_rows = 0;
};

struct ScoreResult {
  int num_links = 0, num_hypotheses = 0;  // num_hypotheses: the largest N of any link
  // [link * num_hypotheses + h]; entries past a link's own N are zero / inlier_px.
  std::vector<int> samples, inliers;
  std::vector<float> mean_distance, score;
  std::vector<int> best;  // per link, -1 when no template has min_inliers inliers
  EngineTimings timings;
  long long total_samples() const;
};

// Depth and label image of the arm at its predicted poses, for the occlusion test.
struct OcclusionImage {
  cv::Mat depth;  // CV_32F camera z (metres), +inf where no link
  cv::Mat label;  // CV_32S link index, -1 where no link
};

class ScoringBackend;

class TemplateEngine {
 public:
  // device: "" = the default Vulkan device, a device name (part of it), or "cpu".
  TemplateEngine(const Arm& arm, const Camera& camera, const EngineParams& params = {},
                 const std::string& device = "");
  ~TemplateEngine();
  TemplateEngine(TemplateEngine&&) noexcept;
  TemplateEngine& operator=(TemplateEngine&&) noexcept;

  const std::string& device_name() const;
  bool on_device() const;
  const EngineParams& params() const { return params_; }
  int num_links() const { return static_cast<int>(tables_->size()); }
  const Camera& camera() const { return camera_; }

  // distance: CV_32F image of the camera's size, pixels. hypotheses[link]:
  // that link's T_cam_link hypotheses; a link with none is skipped (no work,
  // best -1), so a call can score a few links alone.
  // occlusion: optional depth/label image of the arm at its predicted poses
  // (render_occlusion). direction: optional CV_32FC2 unit tangent of the
  // nearest edge per pixel (EdgeResult::direction) for oriented matching.
  // images_id: nonzero names the images of this call (distance, occlusion,
  // direction); a later call with the same id promises the same images, and
  // on a device they are not copied again (the tracker's grid search and its
  // re-acquisition share one frame's). 0: always copied.
  ScoreResult score(const cv::Mat& distance, const std::vector<std::vector<Pose>>& hypotheses,
                    const OcclusionImage* occlusion = nullptr, const cv::Mat* direction = nullptr,
                    uint64_t images_id = 0);

  // The depth and link-label image of the whole arm at T_cam_link per link,
  // rendered on the engine's GPU (by the C++ renderer for "cpu" and for CPU
  // Vulkan devices, where it is faster).
  OcclusionImage render_occlusion(const std::vector<Pose>& T_cam_link);

  // Every template's samples (CPU): [link][h].
  std::vector<std::vector<std::vector<ContourSample>>> templates(
      const std::vector<std::vector<Pose>>& hypotheses) const;
  std::vector<ContourSample> make_template(int link, const Pose& T_cam_link) const;

  // The packed segment table of a link (as uploaded to the device).
  const ContourTable& contour_table(int link) const { return (*tables_)[link]; }

 private:
  void check_inputs(const cv::Mat& distance, const std::vector<std::vector<Pose>>& hypotheses,
                    const OcclusionImage* occlusion, const cv::Mat* direction) const;

  Camera camera_;
  EngineParams params_;
  std::shared_ptr<const std::vector<ContourTable>> tables_;  // shared with the backend
  std::vector<std::shared_ptr<const Mesh>> meshes_;
  std::unique_ptr<ScoringBackend> backend_;
  std::unique_ptr<class Renderer> renderer_;  // made by the first render_occlusion()
  std::string device_;
};

}  // namespace linktrack
