// Chain alignment: all links' poses fitted to the image together, through the
// kinematic chain. The parameters are one rotation per link about its
// proximal joint (the base link's joint is the mount), so the joints stay
// closed by construction and a link seen end-on, whose own silhouette barely
// fixes its tilt, is held by its neighbours. Damped Gauss-Newton on the
// distances of every visible link's contour samples to the image edges
// (to the edge of the contour's direction found along its normal, or the
// bilinear distance image; Tukey weights cut at inlier_px), with a prior
// that keeps each rotation near its start where the image says little (the
// roll of a tube, links out of view).
//
// This sits between the grid search (method step 12) and the state decision
// (step 13): the grid finds each link to a degree or two, the chain fit to a
// fraction of a pixel; topology filling and the cooperative refinement
// follow.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/pose.h"
#include "linktrack/template_engine.h"

namespace linktrack {

struct ChainAlignParams {
  int iterations = 10;
  int recontour_every = 3;    // contours re-extracted at the current poses
  double inlier_px = 8.0;     // Tukey cut-off
  double prior_px = 1.0;      // per link: pixels of residual per millimetre of motion at the link's end
  double roll_prior_scale = 4.0;  // the roll about a link's own axis is held this much harder
  // The joint-space fit's prior (align_joints), in the same unit at each
  // joint's lever: a link with one or two degrees of freedom needs less
  // holding than one free in all three.
  double joint_prior_px = 0.3;
  int max_points = 150;       // samples per link and iteration (thinned evenly)
  double min_in_image = 0.25; // a link pulls only when this share of its samples is in the image
  double max_step_deg = 5.0;  // larger rotation steps are scaled down
  // Orientation check (the distance image's fit; the edge search below has
  // its own): a sample farther than 1 px from its nearest edge pulls
  // only as much as that edge runs along the sample's contour: the weight is
  // multiplied by |cos| of the angle between the contour's normal and the
  // distance gradient, raised to this power (0 = off). Clutter whose nearest
  // edge runs across the contour then does not drag the link.
  double orientation_power = 4.0;
  // Edge search: each sample pulls towards the nearest edge pixel along its
  // contour's normal, within inlier_px, whose tangent is within search_deg
  // of the contour's, rather than down the distance image. The distance
  // image's nearest edge is often one that runs across the contour (texture,
  // the next ring, a clutter line), which drags the fit or, weighted down by
  // the orientation check, holds it nowhere; the search skips those and
  // finds the right edge behind them. Needs the edge and direction images
  // (align_chain's edges, direction); without them the distance image is used.
  bool edge_search = true;
  double search_deg = 30.0;
};

struct ChainAlignResult {
  int iterations = 0;
  double cost_before = 0, cost_after = 0;  // robust image cost (px^2, summed) plus prior
  std::vector<bool> used;                  // links whose samples pulled
  // At the result: the mean truncated distance (px) of each used link's
  // samples (inlier_px for the others), and their sum over all links: how
  // well the fit sits on the image, comparable between fits from different starts.
  std::vector<double> link_scores;
  double image_score = 0;
};

// edges (CV_8U, non-zero on edges) and direction (CV_32FC2 tangents), as
// EdgeExtractor gives them: for the edge search; null or empty: the distance image.
// T_world_link: the start on entry (joints need not be closed: the chain is
// rebuilt from the base's rotation and each link's rotation), the fit on
// return. distance: CV_32F of the engine camera's size.
// occlusion: optional depth/label image of the arm (near the start poses);
// samples it shows hidden behind another link do not pull.
ChainAlignResult align_chain(const TemplateEngine& engine, const Arm& arm, const Pose& T_world_cam,
                             const cv::Mat& distance, std::vector<Pose>& T_world_link,
                             const ChainAlignParams& params = {}, const OcclusionImage* occlusion = nullptr,
                             double occlusion_margin_m = 0.004, const cv::Mat* edges = nullptr,
                             const cv::Mat* direction = nullptr);

// The chain rebuilt from each link's rotation: the base link's proximal
// point at the mount, each child's proximal point at its parent's distal point.
std::vector<Pose> close_chain(const Arm& arm, const std::vector<Pose>& T_world_link);

}  // namespace linktrack
