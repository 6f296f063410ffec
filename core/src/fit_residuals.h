// Internal: what the two chain fits (chain_align.cpp over link rotations,
// joint_align.cpp over joint positions) share: each link's contour samples
// at the current poses, each sample's robust residual against the image's
// edges, and the fit's own score at its result.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>
#include <vector>

#include "linktrack/arm.h"
#include "linktrack/chain_align.h"
#include "linktrack/pose.h"
#include "linktrack/template_engine.h"

namespace linktrack::detail {

// Per link: the model points that pull (thinned, occluded ones dropped) and
// their contour normals in the image; used: the link is enough in the image.
struct FitSamples {
  std::vector<std::vector<Eigen::Vector3f>> points;
  std::vector<std::vector<Eigen::Vector2f>> normals;
  std::vector<char> used;
};

// Runs f(l) for every link on the threads; each call writes its own entries only.
void for_each_link(int n, const std::function<void(int)>& f);

void collect_samples(const TemplateEngine& engine, const Pose& T_cam_world, const std::vector<Pose>& T_world_link,
                     const ChainAlignParams& params, const OcclusionImage* occlusion, double occlusion_margin_m,
                     FitSamples& out);

// The image the residuals are read from.
class EdgeResiduals {
 public:
  EdgeResiduals(const Camera& camera, const Pose& T_cam_world, const cv::Mat& distance, const ChainAlignParams& params,
                const cv::Mat* edges, const cv::Mat* direction, const char* who);

  struct Residual {
    double d = 0, w = 0;                            // distance (px) and its robust weight
    Eigen::RowVector3d J = Eigen::RowVector3d::Zero();  // d(distance)/d(world point)
  };
  // The residual of world point xw with contour normal n; false when it
  // gives none (behind the camera, outside the image). cost gets the robust
  // cost of the sample (inlier_px^2 for an outlier).
  bool at(const Eigen::Vector3d& xw, const Eigen::Vector2f& n, Residual& r, double& cost) const;

 private:
  const Camera& cam_;
  Pose T_cam_world_;
  const cv::Mat& D_;
  const ChainAlignParams& p_;
  const cv::Mat *edges_, *direction_;
  bool search_;
  double max_dot_;
};

// The fit's evidence at the result (result.used, link_scores, image_score), as the engine would score it.
void score_fit(const TemplateEngine& engine, const Pose& T_cam_world, const cv::Mat& distance,
               const std::vector<Pose>& T_world_link, const FitSamples& samples, const ChainAlignParams& params,
               ChainAlignResult& result);

}  // namespace linktrack::detail
