// TrackerConfig <-> JSON and its key table: each key is declared once, with
// its unit and description, and the reader, the writer, validate()'s
// messages and docs/configuration.md all follow that declaration.
#include "linktrack/tracker_config.h"

#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <utility>

#include "input_limits.h"
#include "json_util.h"
#include "linktrack/error.h"

namespace linktrack {

namespace {

using detail::Json;

template <class E>
using Names = std::vector<std::pair<std::string, E>>;

const Names<Alignment>& alignment_names() {
  static const Names<Alignment> n{{"chain", Alignment::Chain}, {"links", Alignment::Links}, {"none", Alignment::None}};
  return n;
}
const Names<MotionModel>& motion_names() {
  static const Names<MotionModel> n{{"velocity", MotionModel::Velocity}, {"constant", MotionModel::Constant}};
  return n;
}
// "center" is read as well, never written.
const Names<Pivot>& pivot_names() {
  static const Names<Pivot> n{{"centre", Pivot::MeshCentre}, {"proximal", Pivot::Proximal}, {"center", Pivot::MeshCentre}};
  return n;
}

template <class E>
std::string one_of(const Names<E>& names) {
  std::string s;
  for (const auto& [name, value] : names) {
    if (name == "center") continue;
    s += (s.empty() ? "" : ", ") + ("\"" + name + "\"");
  }
  return s;
}

// One JSON object's keys: name -> (write, read, description), and the keys
// of older layouts with their new places.
class Fields {
 public:
  template <class T>
  Fields& add(const std::string& key, T& value, const std::string& unit, const std::string& doc) {
    Entry& e = entry(key, type_name<T>(), unit, doc);
    e.write = [&value](Json& j, const std::string& k) { j[k] = value; };
    e.read = [&value](const Json& j, const std::string& where) {
      try {
        value = j.get<T>();
      } catch (const Json::exception&) {
        throw FormatError(where + ": expected " + type_name<T>() + ", found " + detail::brief(j));
      }
    };
    return *this;
  }
  template <class E>
  Fields& add_enum(const std::string& key, E& value, const Names<E>& names, const std::string& doc) {
    Entry& e = entry(key, "one of " + one_of(names), "", doc);
    e.write = [&value, &names](Json& j, const std::string& k) {
      for (const auto& [name, v] : names)
        if (v == value) {
          j[k] = name;
          return;
        }
    };
    e.read = [&value, &names](const Json& j, const std::string& where) {
      if (j.is_string())
        for (const auto& [name, v] : names)
          if (j == name) {
            value = v;
            return;
          }
      throw FormatError(where + ": expected " + one_of(names) + ", found " + detail::brief(j));
    };
    return *this;
  }
  // A nested object; `was` (when given) is what the key held in the older
  // flat layout (a scalar), named in the error when a file still has it.
  Fields& nest(const std::string& key, Fields sub, const std::string& doc, const std::string& was = "") {
    auto shared = std::make_shared<Fields>(std::move(sub));
    Entry& e = entry(key, "object", "", doc);
    e.sub = shared;
    e.write = [shared](Json& j, const std::string& k) { j[k] = shared->to_json(); };
    e.read = [shared, was](const Json& j, const std::string& where) {
      if (!j.is_object() && !was.empty())
        throw FormatError(where + ": expected an object (the older flat key is now " + was + ")");
      shared->from_json(j, where);
    };
    return *this;
  }
  Fields& moved(const std::string& old_key, const std::string& new_key) {
    moved_[old_key] = new_key;
    return *this;
  }

  Json to_json() const {
    Json j = Json::object();
    for (const auto& k : order_) entries_.at(k).write(j, k);
    return j;
  }
  void from_json(const Json& j, const std::string& where) const {
    if (!j.is_object()) throw FormatError(where + ": expected an object, found " + detail::brief(j));
    for (auto it = j.begin(); it != j.end(); ++it) {
      auto e = entries_.find(it.key());
      if (e != entries_.end()) {
        e->second.read(it.value(), where + "." + it.key());
        continue;
      }
      auto m = moved_.find(it.key());
      if (m != moved_.end())
        throw FormatError(where + "." + it.key() + ": renamed: this key is now " + m->second +
                          " (docs/configuration.md)");
      std::string known;
      for (const auto& k : order_) known += (known.empty() ? "" : ", ") + k;
      throw FormatError(where + "." + it.key() + ": unknown key (known: " + known + ")");
    }
  }
  void describe(const std::string& prefix, std::vector<ConfigKey>& out) const {
    const Json j = to_json();
    for (const auto& k : order_) {
      const Entry& e = entries_.at(k);
      if (e.sub) {
        e.sub->describe(prefix + k + ".", out);
        continue;
      }
      out.push_back({prefix + k, e.type, j.at(k).dump(), e.unit, e.doc});
    }
  }

 private:
  struct Entry {
    std::string type, unit, doc;
    std::function<void(Json&, const std::string&)> write;
    std::function<void(const Json&, const std::string&)> read;
    std::shared_ptr<Fields> sub;
  };
  Entry& entry(const std::string& key, const std::string& type, const std::string& unit, const std::string& doc) {
    if (entries_.count(key)) throw std::logic_error("TrackerConfig: key " + key + " declared twice");
    if (doc.empty()) throw std::logic_error("TrackerConfig: key " + key + " has no description");
    order_.push_back(key);
    Entry& e = entries_[key];
    e.type = type, e.unit = unit, e.doc = doc;
    return e;
  }
  template <class T>
  static std::string type_name() {
    if constexpr (std::is_same_v<T, bool>) return "true or false";
    else if constexpr (std::is_integral_v<T>) return "an integer";
    else if constexpr (std::is_floating_point_v<T>) return "a number";
    else return "a string";
  }
  std::map<std::string, Entry> entries_;
  std::map<std::string, std::string> moved_;
  std::vector<std::string> order_;
};

Fields grid_fields(ViewpointGrid& g, const std::string& what) {
  Fields f;
  f.add("A", g.A, "steps", "latitude steps each side of " + what + " (a in [-A, A])")
      .add("B", g.B, "steps", "longitude steps each side (b in [-B, B])")
      .add("delta_deg", g.delta_deg, "deg", "the grid's angular step")
      .add_enum("pivot", g.pivot, pivot_names(), "the point the viewpoints turn about: the mesh's centre or the link's proximal joint");
  return f;
}

Fields config_fields(TrackerConfig& c) {
  Fields edges;
  edges.add("blur_sigma", c.edges.blur_sigma, "px", "Gaussian pre-blur (0: none)")
      .add("canny_low", c.edges.canny_low, "grey/px", "Canny: an edge continues while the Sobel magnitude is above this")
      .add("canny_high", c.edges.canny_high, "grey/px", "Canny: an edge starts above this Sobel magnitude")
      .add("min_segment_px", c.edges.min_segment_px, "px", "8-connected edge chains with fewer pixels are dropped")
      .add("max_distance_px", c.edges.max_distance_px, "px", "the distance image is clamped here")
      .add("min_contrast", c.edges.min_contrast, "grey", "an image whose grey levels span less is blank (frame not used)")
      .add("colour", c.edges.colour, "", "colour images: Canny on the strongest channel's gradient rather than on grey")
      .add("roi", c.edges.roi, "", "look for edges only about the arm's predicted image")
      .add("roi_margin_px", c.edges.roi_margin_px, "px", "margin around that region, beyond the longest link's image length");
  Fields engine;
  engine.add("spacing_px", c.engine.contour.spacing_px, "px", "contour sample spacing")
      .add("crease_deg", c.engine.contour.crease_deg, "deg", "dihedral angle above which a mesh edge is a crease")
      .add("near_m", c.engine.contour.near_m, "m", "contour segments with an end closer to the camera are dropped")
      .add("min_inliers", c.engine.min_inliers, "samples", "a template with fewer inliers cannot win (nor a link be tracked)")
      .add("occlusion", c.engine.occlusion, "", "samples hidden by another link at its predicted pose do not count")
      .add("occlusion_margin_m", c.engine.occlusion_margin_m, "m", "a sample is hidden when another link is this much in front")
      .add("occlusion_downsample", c.engine.occlusion_downsample, "", "the occlusion image at 1/n of the camera's resolution (1 to 4)")
      .add("orientation_deg", c.engine.orientation_deg, "deg", "oriented score: a sample is an inlier only within this angle of the edge's tangent")
      .add("threads", c.engine.threads, "", "CPU reference engine: worker threads (0: all cores)")
      .moved("inlier_px", "inlier_px");
  Fields grid = grid_fields(c.grid, "the prediction");
  grid.nest("recovery", grid_fields(c.grid.recovery, "the last good pose"), "the wider search after the whole arm was lost")
      .add("oriented", c.grid.oriented, "", "score the grid with the oriented test (engine.orientation_deg)")
      .add("switch_margin_px", c.grid.switch_margin_px, "px", "the grid's best replaces the prediction only when better by this");
  Fields prediction;
  prediction.add_enum("motion_model", c.prediction.model, motion_names(),
                      "velocity: tracked links move on as they moved, the others keep their joints; constant: the last poses")
      .add("damping", c.prediction.damping, "", "the share of the last motion carried on");
  Fields chain;
  chain.add("iterations", c.alignment.chain.iterations, "", "Gauss-Newton iterations")
      .add("recontour_every", c.alignment.chain.recontour_every, "iterations", "contours re-extracted at the current poses")
      .add("prior_px", c.alignment.chain.prior_px, "px/mm", "prior per link: pixels of residual per millimetre of motion at its end")
      .add("joint_prior_px", c.alignment.chain.joint_prior_px, "px/mm", "the joint-space fit's prior (URDF arms), at each joint's lever")
      .add("roll_prior_scale", c.alignment.chain.roll_prior_scale, "", "the roll about a link's own axis is held this much harder")
      .add("max_points", c.alignment.chain.max_points, "samples", "samples per link and iteration (thinned evenly)")
      .add("min_in_image", c.alignment.chain.min_in_image, "", "a link pulls only with this share of its samples in the image")
      .add("max_step_deg", c.alignment.chain.max_step_deg, "deg", "larger rotation steps are scaled down")
      .add("orientation_power", c.alignment.chain.orientation_power, "", "weight times |cos| of contour normal to distance gradient, to this power (0: off)")
      .add("edge_search", c.alignment.chain.edge_search, "", "pull each sample to the nearest edge along its normal with a matching tangent")
      .add("search_deg", c.alignment.chain.search_deg, "deg", "the edge search's tangent tolerance (90: any edge)")
      .moved("inlier_px", "inlier_px");
  Fields links;
  links.add("iterations", c.alignment.links.iterations, "", "Gauss-Newton iterations")
      .add("recontour_every", c.alignment.links.recontour_every, "iterations", "contours re-extracted at the current pose")
      .add("prior_px", c.alignment.links.prior_px, "px/mm", "prior weight per sample: pixels per mm (or per degree times the link radius)")
      .add("max_points", c.alignment.links.max_points, "samples", "samples used per iteration (thinned evenly)")
      .add("max_step_mm", c.alignment.links.max_step_mm, "mm", "a larger step is scaled down")
      .moved("inlier_px", "inlier_px");
  Fields alignment;
  alignment.add_enum("method", c.alignment.method, alignment_names(),
                     "chain: all links through the kinematic chain; links: each tracked link alone; none: the grid's poses")
      .add("two_starts", c.alignment.two_starts, "", "the chain fit also from the last poses; the better fit wins")
      .add("start_from_grid", c.alignment.start_from_grid, "", "start the chain fit from the grid's best rotations (always after a loss)")
      .nest("chain", std::move(chain), "the chain fit (method chain)")
      .nest("links", std::move(links), "the per-link alignment (method links)");
  Fields reacquire;
  reacquire.add("enabled", c.reacquire.enabled, "", "search guessed links (and one tracked link in turn) over their whole joint cone")
      .add("descend", c.reacquire.descend, "", "re-aim the links below a swung one, from the base outwards")
      .add("step_deg", c.reacquire.step_deg, "deg", "rings of the cone's axis directions, this far apart")
      .add("max_bend_deg", c.reacquire.max_bend_deg, "deg", "the cone reaches the joint's max_bend_deg, at most this")
      .add("margin_px", c.reacquire.margin_px, "px", "the trial replaces the guess when better by this (link, parent and subtree)")
      .add("confirm_in_image", c.reacquire.confirm_in_image, "", "a link is confirmed once tracked with this share of its template in the image")
      .add("check_every", c.reacquire.check_every, "frames", "a tracked link is checked every this many frames (0: never)");
  Fields refine;
  refine.add("alpha", c.refine.alpha, "1/u", "weight of the joint gaps")
      .add("beta", c.refine.beta, "1/u", "weight of the motion from the estimate")
      .add("gamma", c.refine.gamma, "1/px", "weight of the image evidence (mean robust distance)")
      .add("joint_limits", c.refine.joint_limits, "", "bends within max_bend_deg as constraints")
      .add("max_evaluations", c.refine.max_evaluations, "", "energy and gradient evaluations at most (a deterministic budget)")
      .add("time_budget_ms", c.refine.time_budget_ms, "ms", "wall-clock budget (0: none; results would depend on the load)")
      .add("length_unit_m", c.refine.length_unit_m, "m", "u: gaps and motions are measured in this unit")
      .add("max_step", c.refine.max_step, "u", "bound on each increment coordinate")
      .add("max_points", c.refine.max_points, "samples", "model points per tracked link at most (0: all)")
      .add("skip_consistent", c.refine.skip_consistent, "", "run only on an estimate with an open joint or a bend past its limit")
      .add("consistent_gap_m", c.refine.consistent_gap_m, "m", "a joint open by more than this is inconsistent")
      .add("rounds", c.refine.rounds, "", "refinement rounds, contours re-extracted at the refined poses between them")
      .moved("inlier_px", "inlier_px");
  Fields states;
  states.add("min_inlier_ratio", c.states.min_inlier_ratio, "", "tracked: at least this share of the template's samples inliers")
      .add("max_score_px", c.states.max_score_px, "px", "tracked: truncated chamfer score at most this")
      .add("min_in_image", c.states.min_in_image, "", "tracked: at least this share of the template's samples in the image")
      .add("min_oriented_ratio", c.states.min_oriented_ratio, "", "tracked: this share of samples inliers of the oriented score (0: off)")
      .add("oriented_min_width_px", c.states.oriented_min_width_px, "px", "the oriented test only for tubes at least this wide in the image")
      .add("min_tracked_links", c.states.min_tracked_links, "links", "fewer tracked: the whole arm is lost and recovery starts")
      .add("lost_after_s", c.states.lost_after_s, "s", "a link filled this long without a tracked neighbour is lost");
  Fields rig;
  rig.add("ring_radius_m", c.rig.ring_radius_m, "m", "the camera ring's radius about the body's vertical axis")
      .add("ring_height_m", c.rig.ring_height_m, "m", "the ring's height")
      .add("pitch_min_deg", c.rig.pitch_min_deg, "deg", "the camera's lowest pitch")
      .add("pitch_max_deg", c.rig.pitch_max_deg, "deg", "the camera's highest pitch");
  Fields f;
  f.add("device", c.device, "", "\"\": the default Vulkan device; a device name; or \"cpu\" (the C++ reference)")
      .add("inlier_px", c.inlier_px, "px", "inlier distance L of the engine, chain fit, link alignment and refinement")
      .nest("edges", std::move(edges), "edge extraction (step 4)")
      .nest("engine", std::move(engine), "the template engine")
      .nest("grid", std::move(grid), "the viewpoint search about each link's prediction")
      .nest("prediction", std::move(prediction), "the motion model")
      .nest("alignment", std::move(alignment), "the fit after the grid search", "alignment.method")
      .nest("reacquire", std::move(reacquire), "re-acquisition over the joint cones", "reacquire.enabled")
      .nest("refine", std::move(refine), "the joint refinement (step 6)")
      .nest("states", std::move(states), "tracked, filled, lost (step 7)")
      .nest("rig", std::move(rig), "the camera rig's geometry (step 5)")
      .moved("recovery_grid", "grid.recovery")
      .moved("oriented_grid", "grid.oriented")
      .moved("switch_margin_px", "grid.switch_margin_px")
      .moved("edge_roi", "edges.roi")
      .moved("edge_roi_margin_px", "edges.roi_margin_px")
      .moved("motion_model", "prediction.motion_model")
      .moved("velocity_damping", "prediction.damping")
      .moved("occlusion", "engine.occlusion")
      .moved("start_from_grid", "alignment.start_from_grid")
      .moved("two_starts", "alignment.two_starts")
      .moved("chain", "alignment.chain")
      .moved("align", "alignment.links")
      .moved("reacquire_descend", "reacquire.descend")
      .moved("reacquire_step_deg", "reacquire.step_deg")
      .moved("reacquire_max_bend_deg", "reacquire.max_bend_deg")
      .moved("reacquire_margin_px", "reacquire.margin_px")
      .moved("reacquire_confirm_in_image", "reacquire.confirm_in_image")
      .moved("reacquire_check_every", "reacquire.check_every")
      .moved("refine_rounds", "refine.rounds");
  for (const char* k : {"min_inlier_ratio", "max_score_px", "min_in_image", "min_oriented_ratio", "oriented_min_width_px",
                        "min_tracked_links", "lost_after_s"})
    f.moved(k, std::string("states.") + k);
  return f;
}

void check(bool ok, const std::string& where, const std::string& key, const std::string& problem) {
  if (!ok) throw FormatError(where + "." + key + ": " + problem);
}

void check_grid(const ViewpointGrid& g, const std::string& where, const std::string& key) {
  check(g.A >= 0, where, key + ".A", "must be >= 0");
  check(g.B >= 0, where, key + ".B", "must be >= 0");
}

}  // namespace

std::string to_string(Alignment a) {
  for (const auto& [name, v] : alignment_names())
    if (v == a) return name;
  return "?";
}

void TrackerConfig::validate(const std::string& where) const {
  check(inlier_px > 0, where, "inlier_px", "must be positive");
  // The stages' own inlier_px are not the tracker's: a value set there would be ignored.
  const std::string shared = "is TrackerConfig::inlier_px (shared by the engine, the chain fit, the link "
                             "alignment and the refinement); set that instead";
  check(engine.inlier_px == EngineParams{}.inlier_px, where, "engine.inlier_px", shared);
  check(alignment.chain.inlier_px == ChainAlignParams{}.inlier_px, where, "alignment.chain.inlier_px", shared);
  check(alignment.links.inlier_px == AlignParams{}.inlier_px, where, "alignment.links.inlier_px", shared);
  check(refine.inlier_px == RefineParams{}.inlier_px, where, "refine.inlier_px", shared);
  check_grid(grid, where, "grid");
  check_grid(grid.recovery, where, "grid.recovery");
  check(prediction.model == MotionModel::Velocity || prediction.model == MotionModel::Constant, where,
        "prediction.motion_model", "expected " + one_of(motion_names()));
  check(alignment.method == Alignment::Chain || alignment.method == Alignment::Links || alignment.method == Alignment::None,
        where, "alignment.method", "expected " + one_of(alignment_names()));
  check(reacquire.step_deg > 0 && reacquire.step_deg <= 90, where, "reacquire.step_deg", "must be in (0, 90] degrees");
  check(reacquire.max_bend_deg >= 0 && reacquire.max_bend_deg <= 180, where, "reacquire.max_bend_deg",
        "must be in [0, 180] degrees");
  check(reacquire.confirm_in_image >= 0 && reacquire.confirm_in_image <= 1, where, "reacquire.confirm_in_image",
        "must be in [0, 1]");
  check(reacquire.check_every >= 0, where, "reacquire.check_every", "must be >= 0 (0: no check-ups)");
  check(edges.roi_margin_px >= 0, where, "edges.roi_margin_px", "must be >= 0");
  check(refine.rounds >= 0, where, "refine.rounds", "must be >= 0");
  check(states.max_score_px > 0, where, "states.max_score_px", "must be positive");
  check(states.min_oriented_ratio >= 0 && states.min_oriented_ratio <= 1, where, "states.min_oriented_ratio",
        "must be in [0, 1]");
  check(states.oriented_min_width_px >= 0, where, "states.oriented_min_width_px", "must be >= 0");
  check(engine.occlusion_downsample >= 1 && engine.occlusion_downsample <= kMaxOcclusionDownsample, where,
        "engine.occlusion_downsample",
        "must be 1 to " + std::to_string(kMaxOcclusionDownsample) + " (1: the camera's resolution)");
  check(alignment.chain.search_deg > 0 && alignment.chain.search_deg <= 90, where, "alignment.chain.search_deg",
        "must be in (0, 90] degrees (90: any edge)");
  check(engine.orientation_deg > 0 && engine.orientation_deg <= 90, where, "engine.orientation_deg",
        "must be in (0, 90] degrees (90: no orientation test)");
}

EngineParams TrackerConfig::engine_params() const {
  EngineParams p = engine;
  p.inlier_px = inlier_px;
  return p;
}
ChainAlignParams TrackerConfig::chain_params() const {
  ChainAlignParams p = alignment.chain;
  p.inlier_px = inlier_px;
  return p;
}
AlignParams TrackerConfig::link_params() const {
  AlignParams p = alignment.links;
  p.inlier_px = inlier_px;
  return p;
}
RefineParams TrackerConfig::refine_params() const {
  RefineParams p = refine;
  p.inlier_px = inlier_px;
  return p;
}

std::string TrackerConfig::to_json() const {
  TrackerConfig copy = *this;
  return config_fields(copy).to_json().dump(2);
}

TrackerConfig TrackerConfig::from_json(const std::string& text, const std::string& where) {
  Json j;
  detail::check_json_nesting(text, where);  // nlohmann-json and dump() recurse per level
  try {
    j = Json::parse(text);
  } catch (const Json::exception& e) {
    throw FormatError(where + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  TrackerConfig c;
  config_fields(c).from_json(j, where);
  c.validate(where);
  return c;
}

TrackerConfig TrackerConfig::from_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw FileError(path + ": cannot open configuration file");
  std::stringstream ss;
  ss << f.rdbuf();
  return from_json(ss.str(), path);
}

std::vector<ConfigKey> TrackerConfig::keys() {
  TrackerConfig defaults;
  std::vector<ConfigKey> out;
  config_fields(defaults).describe("", out);
  return out;
}

}  // namespace linktrack
