// Per-link chamfer alignment: the pose of one link refined continuously
// against the distance image, from the best template of the grid search.
// The grid resolves the pose to its step (a degree or two); this resolves it
// to a fraction of a pixel before the cooperative refinement joins the links.
//
// Damped Gauss-Newton (Levenberg-Marquardt) on the distances of the link's
// contour samples to the nearest image edge (bilinear distance image, its
// gradient by central differences), robust by a Tukey weight that ignores
// samples farther than inlier_px, with a prior that holds the pose near its
// start in the directions the image does not fix (the roll of a tube, a link
// half out of the image). The contour is re-extracted from the mesh at the
// current pose every `recontour_every` iterations (silhouettes slide).
#pragma once

#include <opencv2/core.hpp>

#include "linktrack/pose.h"
#include "linktrack/template_engine.h"

namespace linktrack {

struct AlignParams {
  int iterations = 8;
  int recontour_every = 3;
  double inlier_px = 8.0;      // Tukey cut-off: farther samples do not pull
  double prior_px = 0.05;      // prior weight per sample: pixels of image residual per mm / per (deg * link radius)
  int max_points = 200;        // samples used per iteration (thinned evenly)
  double max_step_mm = 10.0;   // a step larger than this is scaled down
};

struct AlignResult {
  Pose T_cam_link;
  double score_before = 0, score_after = 0;  // mean truncated distance (px) of the samples
  int inliers = 0, samples = 0;              // at the result
  int iterations = 0;
};

// distance: CV_32F of the engine camera's size.
AlignResult align_link(const TemplateEngine& engine, int link, const cv::Mat& distance, const Pose& T_cam_link,
                       const AlignParams& params = {});

}  // namespace linktrack
