// The tracker's configuration, one group per stage of the method (edges,
// engine, grid, prediction, alignment, re-acquisition, refinement, states,
// rig). Every key's meaning, unit and default is in TrackerConfig::keys()
// (tracker_config.cpp), which the JSON reader and writer use and
// docs/configuration.md is generated from; validate() is called by the
// Tracker's constructor and by from_json(), so C++ and JSON users get the
// same errors.
//
//   TrackerConfig c;                       // the defaults
//   c.reacquire.enabled = false;
//   c.alignment.method = Alignment::Links;
//   c.validate();                          // throws FormatError naming the key
//   TrackerConfig d = TrackerConfig::from_json(R"({"grid": {"A": 3}})", "my.json");
#pragma once

#include <string>
#include <vector>

#include "linktrack/align.h"
#include "linktrack/chain_align.h"
#include "linktrack/edges.h"
#include "linktrack/prediction.h"
#include "linktrack/refine.h"
#include "linktrack/rig.h"
#include "linktrack/template_engine.h"
#include "linktrack/viewpoints.h"

namespace linktrack {

// After the grid search: fit every link through the kinematic chain, align
// each tracked link on its own, or keep the grid's poses.
enum class Alignment { Chain, Links, None };
std::string to_string(Alignment a);

// Step 4: the edge extractor's parameters and where it looks.
struct EdgeConfig : EdgeParams {
  // Edges only about the arm's predicted image: every link's predicted mesh
  // box, widened by the longest link's image length (re-acquisition swings a
  // link about its joint) and roi_margin_px.
  bool roi = true;
  double roi_margin_px = 24.0;
};

// The template engine's parameters (its inlier_px is TrackerConfig::inlier_px).
struct EngineConfig : EngineParams {
  bool occlusion = true;  // samples hidden by another link at its predicted pose do not count
};

// The per-frame viewpoint search about each link's prediction (its A, B,
// delta_deg and pivot), and the wider one after the whole arm was lost.
struct GridConfig : ViewpointGrid {
  GridConfig() : ViewpointGrid{2, 2, 3.0, Pivot::MeshCentre} {}
  ViewpointGrid recovery{7, 7, 4.0, Pivot::MeshCentre};
  // Score the grid with the oriented test (engine.orientation_deg); off
  // because on small images a tube's true pose fails it for half its samples.
  bool oriented = false;
  // The grid's best replaces the prediction only when it scores better by
  // this much: on a flat score the prediction is the better guess.
  double switch_margin_px = 0.05;
};

// The fit after the grid search (step 4: chain_align.h, joint_align.h, align.h).
struct AlignmentConfig {
  Alignment method = Alignment::Chain;
  bool two_starts = true;        // the chain fit also from the last poses; the better fit wins
  bool start_from_grid = false;  // start from the grid's best rotations (always after a loss)
  ChainAlignParams chain;        // its inlier_px is TrackerConfig::inlier_px
  AlignParams links;             // method Links; its inlier_px is TrackerConfig::inlier_px
};

// Re-acquisition (reacquire.cpp): a link whose pose is only a guess, and in
// turn one tracked link, searched over its whole joint cone from its
// parent's pose with the oriented score; a clearly better template, fitted,
// replaces the guess. Runs with alignment Chain (it fits by it).
struct ReacquireConfig {
  bool enabled = true;
  bool descend = true;             // re-aim the links below a swung one, base outwards
  double step_deg = 7.0;           // rings of the cone's axis directions
  double max_bend_deg = 60.0;      // the cone's extent at most (a joint without a limit costs hundreds of templates)
  double margin_px = 0.25;         // the trial must beat the guess by this, summed over the link, parent and subtree
  double confirm_in_image = 0.95;  // a link is confirmed once tracked with this share of its template in the image
  int check_every = 1;             // frames between check-ups of tracked links (0: none)
};

// The refinement (step 6, refine.h) on a budget of evaluations (not time,
// so results do not depend on the machine's load), run only where the
// estimate is inconsistent; its inlier_px is TrackerConfig::inlier_px.
struct RefineConfig : RefineParams {
  RefineConfig() {
    max_evaluations = 60;
    skip_consistent = true;
  }
  int rounds = 1;  // contour re-extraction at the refined poses between rounds
};

// Step 7: when a link counts as tracked, and when the arm or a link is lost.
struct StateConfig {
  double min_inlier_ratio = 0.35;  // of the template's samples inliers (and at least engine.min_inliers)
  double max_score_px = 4.5;       // truncated chamfer score at most
  double min_in_image = 0.5;       // of the template's samples inside the image
  // At the fitted pose, this share of the samples inliers of the oriented
  // score: over texture nearly every sample is near some edge, few near one
  // along the contour. Only for tubes at least oriented_min_width_px wide in
  // the image (thinner, the edge directions are too rough). 0 turns it off.
  double min_oriented_ratio = 0.5;
  double oriented_min_width_px = 25.0;
  int min_tracked_links = 1;  // fewer: the whole arm is lost and recovery starts
  double lost_after_s = 1.0;  // a link filled this long without a tracked neighbour is lost
};

// One key of the JSON configuration, as docs/configuration.md lists it.
struct ConfigKey {
  std::string key;           // dotted path, e.g. "reacquire.step_deg"
  std::string type;          // "boolean", "integer", "number", "string" or "one of ..."
  std::string default_json;  // the default, as JSON
  std::string unit;          // "px", "deg", "m", "s", "ms", "" when none
  std::string description;   // one line
};

struct TrackerConfig {
  std::string device;  // "" = default Vulkan device, a device name, or "cpu"
  // The inlier distance L of every stage that scores a contour against the
  // distance image (engine, chain fit, link alignment, refinement): their
  // scores are compared with each other, so they must agree.
  double inlier_px = 8.0;
  EdgeConfig edges;
  EngineConfig engine;
  GridConfig grid;
  MotionParams prediction;
  AlignmentConfig alignment;
  ReacquireConfig reacquire;
  RefineConfig refine;
  StateConfig states;
  RigParams rig;

  // Throws FormatError "<where>.<key>: <problem>" for the first bad value.
  void validate(const std::string& where = "TrackerConfig") const;

  // The stages' parameters with the shared values filled in.
  EngineParams engine_params() const;
  ChainAlignParams chain_params() const;
  AlignParams link_params() const;
  RefineParams refine_params() const;

  // JSON: nested objects as the structs; keys missing from a file keep their
  // defaults; unknown keys are an error (a typo would silently change
  // nothing), and a key of an older layout names its new place.
  std::string to_json() const;
  static TrackerConfig from_json(const std::string& text, const std::string& where);
  static TrackerConfig from_file(const std::string& path);
  // Every key, by group in the order of the stages, with its default.
  static std::vector<ConfigKey> keys();
};

}  // namespace linktrack
