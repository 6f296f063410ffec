// TrackerConfig <-> JSON: every key written with its default, every key of a
// file checked (an unknown key is an error naming it).
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "input_limits.h"
#include "json_util.h"
#include "linktrack/error.h"
#include "linktrack/tracker.h"

namespace linktrack {

namespace {

using detail::Json;

// One JSON object's fields: name -> (write, read).
class Fields {
 public:
  template <class T>
  Fields& add(const std::string& key, T& value) {
    write_[key] = [&value](Json& j, const std::string& k) { j[k] = value; };
    read_[key] = [&value](const Json& j, const std::string& where) {
      try {
        value = j.get<T>();
      } catch (const Json::exception&) {
        throw FormatError(where + ": expected " + type_name<T>() + ", found " + detail::brief(j));
      }
    };
    order_.push_back(key);
    return *this;
  }
  Fields& add_pivot(const std::string& key, Pivot& value) {
    write_[key] = [&value](Json& j, const std::string& k) { j[k] = value == Pivot::Proximal ? "proximal" : "centre"; };
    read_[key] = [&value](const Json& j, const std::string& where) {
      if (j == "proximal") value = Pivot::Proximal;
      else if (j == "centre" || j == "center") value = Pivot::MeshCentre;
      else throw FormatError(where + ": expected \"centre\" or \"proximal\", found " + detail::brief(j));
    };
    order_.push_back(key);
    return *this;
  }
  Fields& nest(const std::string& key, Fields sub) {
    auto shared = std::make_shared<Fields>(std::move(sub));
    write_[key] = [shared](Json& j, const std::string& k) { j[k] = shared->to_json(); };
    read_[key] = [shared](const Json& j, const std::string& where) { shared->from_json(j, where); };
    order_.push_back(key);
    return *this;
  }
  Json to_json() const {
    Json j = Json::object();
    for (const auto& k : order_) write_.at(k)(j, k);
    return j;
  }
  void from_json(const Json& j, const std::string& where) const {
    if (!j.is_object()) throw FormatError(where + ": expected an object");
    for (auto it = j.begin(); it != j.end(); ++it) {
      auto r = read_.find(it.key());
      if (r == read_.end()) {
        std::string known;
        for (const auto& k : order_) known += (known.empty() ? "" : ", ") + k;
        throw FormatError(where + "." + it.key() + ": unknown key (known: " + known + ")");
      }
      r->second(it.value(), where + "." + it.key());
    }
  }

 private:
  template <class T>
  static std::string type_name() {
    if constexpr (std::is_same_v<T, bool>) return "true or false";
    else if constexpr (std::is_integral_v<T>) return "an integer";
    else if constexpr (std::is_floating_point_v<T>) return "a number";
    else return "a string";
  }
  std::map<std::string, std::function<void(Json&, const std::string&)>> write_;
  std::map<std::string, std::function<void(const Json&, const std::string&)>> read_;
  std::vector<std::string> order_;
};

Fields grid_fields(ViewpointGrid& g) {
  Fields f;
  f.add("A", g.A).add("B", g.B).add("delta_deg", g.delta_deg).add_pivot("pivot", g.pivot);
  return f;
}

Fields config_fields(TrackerConfig& c) {
  Fields edges;
  edges.add("blur_sigma", c.edges.blur_sigma)
      .add("canny_low", c.edges.canny_low)
      .add("canny_high", c.edges.canny_high)
      .add("min_segment_px", c.edges.min_segment_px)
      .add("max_distance_px", c.edges.max_distance_px)
      .add("min_contrast", c.edges.min_contrast)
      .add("colour", c.edges.colour);
  Fields engine;
  engine.add("spacing_px", c.engine.contour.spacing_px)
      .add("crease_deg", c.engine.contour.crease_deg)
      .add("near_m", c.engine.contour.near_m)
      .add("inlier_px", c.engine.inlier_px)
      .add("min_inliers", c.engine.min_inliers)
      .add("occlusion_margin_m", c.engine.occlusion_margin_m)
      .add("occlusion_downsample", c.engine.occlusion_downsample)
      .add("orientation_deg", c.engine.orientation_deg)
      .add("threads", c.engine.threads);
  Fields refine;
  refine.add("alpha", c.refine.alpha)
      .add("beta", c.refine.beta)
      .add("gamma", c.refine.gamma)
      .add("inlier_px", c.refine.inlier_px)
      .add("joint_limits", c.refine.joint_limits)
      .add("max_evaluations", c.refine.max_evaluations)
      .add("time_budget_ms", c.refine.time_budget_ms)
      .add("length_unit_m", c.refine.length_unit_m)
      .add("max_step", c.refine.max_step)
      .add("max_points", c.refine.max_points)
      .add("skip_consistent", c.refine.skip_consistent)
      .add("consistent_gap_m", c.refine.consistent_gap_m);
  Fields align;
  align.add("iterations", c.align.iterations)
      .add("recontour_every", c.align.recontour_every)
      .add("inlier_px", c.align.inlier_px)
      .add("prior_px", c.align.prior_px)
      .add("max_points", c.align.max_points)
      .add("max_step_mm", c.align.max_step_mm);
  Fields chain;
  chain.add("iterations", c.chain.iterations)
      .add("recontour_every", c.chain.recontour_every)
      .add("inlier_px", c.chain.inlier_px)
      .add("prior_px", c.chain.prior_px)
      .add("roll_prior_scale", c.chain.roll_prior_scale)
      .add("joint_prior_px", c.chain.joint_prior_px)
      .add("max_points", c.chain.max_points)
      .add("min_in_image", c.chain.min_in_image)
      .add("max_step_deg", c.chain.max_step_deg)
      .add("orientation_power", c.chain.orientation_power)
      .add("edge_search", c.chain.edge_search)
      .add("search_deg", c.chain.search_deg);
  Fields rig;
  rig.add("ring_radius_m", c.rig.ring_radius_m)
      .add("ring_height_m", c.rig.ring_height_m)
      .add("pitch_min_deg", c.rig.pitch_min_deg)
      .add("pitch_max_deg", c.rig.pitch_max_deg);
  Fields f;
  f.add("device", c.device)
      .nest("edges", std::move(edges))
      .nest("engine", std::move(engine))
      .add("oriented_grid", c.oriented_grid)
      .nest("grid", grid_fields(c.grid))
      .nest("recovery_grid", grid_fields(c.recovery_grid))
      .add("edge_roi", c.edge_roi)
      .add("edge_roi_margin_px", c.edge_roi_margin_px)
      .add("motion_model", c.motion_model)
      .add("velocity_damping", c.velocity_damping)
      .add("min_inlier_ratio", c.min_inlier_ratio)
      .add("max_score_px", c.max_score_px)
      .add("min_in_image", c.min_in_image)
      .add("min_oriented_ratio", c.min_oriented_ratio)
      .add("oriented_min_width_px", c.oriented_min_width_px)
      .add("switch_margin_px", c.switch_margin_px)
      .add("occlusion", c.occlusion)
      .add("alignment", c.alignment)
      .add("start_from_grid", c.start_from_grid)
      .add("two_starts", c.two_starts)
      .add("reacquire", c.reacquire)
      .add("reacquire_step_deg", c.reacquire_step_deg)
      .add("reacquire_max_bend_deg", c.reacquire_max_bend_deg)
      .add("reacquire_margin_px", c.reacquire_margin_px)
      .add("reacquire_confirm_in_image", c.reacquire_confirm_in_image)
      .add("reacquire_check_every", c.reacquire_check_every)
      .add("reacquire_descend", c.reacquire_descend)
      .nest("chain", std::move(chain))
      .nest("align", std::move(align))
      .nest("refine", std::move(refine))
      .add("refine_rounds", c.refine_rounds)
      .add("min_tracked_links", c.min_tracked_links)
      .add("lost_after_s", c.lost_after_s)
      .nest("rig", std::move(rig));
  return f;
}

void validate(const TrackerConfig& c, const std::string& where) {
  if (c.motion_model != "velocity" && c.motion_model != "constant")
    throw FormatError(where + ".motion_model: expected \"velocity\" or \"constant\", found \"" + c.motion_model + "\"");
  if (c.grid.A < 0 || c.grid.B < 0 || c.recovery_grid.A < 0 || c.recovery_grid.B < 0)
    throw FormatError(where + ".grid: A and B must be >= 0");
  if (c.alignment != "chain" && c.alignment != "links" && c.alignment != "none")
    throw FormatError(where + ".alignment: expected \"chain\", \"links\" or \"none\", found \"" + c.alignment + "\"");
  if (!(c.reacquire_step_deg > 0 && c.reacquire_step_deg <= 90))
    throw FormatError(where + ".reacquire_step_deg: must be in (0, 90] degrees");
  if (!(c.reacquire_max_bend_deg >= 0 && c.reacquire_max_bend_deg <= 180))
    throw FormatError(where + ".reacquire_max_bend_deg: must be in [0, 180] degrees");
  if (!(c.reacquire_confirm_in_image >= 0 && c.reacquire_confirm_in_image <= 1))
    throw FormatError(where + ".reacquire_confirm_in_image: must be in [0, 1]");
  if (c.reacquire_check_every < 0) throw FormatError(where + ".reacquire_check_every: must be >= 0 (0: no check-ups)");
  if (!(c.edge_roi_margin_px >= 0)) throw FormatError(where + ".edge_roi_margin_px: must be >= 0");
  if (c.refine_rounds < 0) throw FormatError(where + ".refine_rounds: must be >= 0");
  if (!(c.max_score_px > 0)) throw FormatError(where + ".max_score_px: must be positive");
  if (!(c.min_oriented_ratio >= 0 && c.min_oriented_ratio <= 1))
    throw FormatError(where + ".min_oriented_ratio: must be in [0, 1]");
  if (!(c.oriented_min_width_px >= 0)) throw FormatError(where + ".oriented_min_width_px: must be >= 0");
  if (c.engine.occlusion_downsample < 1 || c.engine.occlusion_downsample > kMaxOcclusionDownsample)
    throw FormatError(where + ".engine.occlusion_downsample: must be 1 to " + std::to_string(kMaxOcclusionDownsample) +
                      " (1: the camera's resolution)");
  if (!(c.chain.search_deg > 0 && c.chain.search_deg <= 90))
    throw FormatError(where + ".chain.search_deg: must be in (0, 90] degrees (90: any edge)");
  if (!(c.engine.orientation_deg > 0 && c.engine.orientation_deg <= 90))
    throw FormatError(where + ".engine.orientation_deg: must be in (0, 90] degrees (90: no orientation test)");
}

}  // namespace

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
  validate(c, where);
  return c;
}

TrackerConfig TrackerConfig::from_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw FileError(path + ": cannot open configuration file");
  std::stringstream ss;
  ss << f.rdbuf();
  return from_json(ss.str(), path);
}

}  // namespace linktrack
