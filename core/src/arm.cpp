#include "linktrack/arm.h"

#include <cmath>
#include <filesystem>
#include <map>

#include "json_util.h"
#include "linktrack/error.h"

namespace linktrack {

using detail::Json;

Arm Arm::from_json(const std::string& path) {
  const Json j = detail::read_json_file(path);
  if (!j.is_object()) throw FormatError(path + ": expected a JSON object at the top level");
  const std::string format = detail::get_string(detail::require(j, "format", path, ""), path, "format");
  if (format != "linkarm/1")
    throw FormatError(path + ": format: expected \"linkarm/1\", found \"" + format + "\"");
  const std::string dir = detail::dirname(path);

  std::string name = j.contains("name") ? detail::get_string(j["name"], path, "name") : "arm";
  const Json& jl = detail::require(j, "links", path, "");
  if (!jl.is_array() || jl.empty()) throw FormatError(path + ": links: expected a non-empty list");
  std::vector<Link> links;
  std::map<std::string, std::shared_ptr<const Mesh>> mesh_cache;
  for (size_t i = 0; i < jl.size(); ++i) {
    const std::string f = "links[" + std::to_string(i) + "]";
    Link l;
    l.name = detail::get_string(detail::require(jl[i], "name", path, f), path, f + ".name");
    const std::string mesh = detail::get_string(detail::require(jl[i], "mesh", path, f), path, f + ".mesh");
    l.mesh_path = detail::join_path(dir, mesh);
    if (jl[i].contains("scale")) l.scale = detail::get_number(jl[i]["scale"], path, f + ".scale");
    if (!(l.scale > 0)) throw FormatError(path + ": " + f + ".scale: must be positive");
    l.proximal = detail::get_vec3(detail::require(jl[i], "proximal", path, f), path, f + ".proximal");
    l.distal = detail::get_vec3(detail::require(jl[i], "distal", path, f), path, f + ".distal");
    const std::string key = l.mesh_path + "@" + std::to_string(l.scale);
    auto it = mesh_cache.find(key);
    if (it == mesh_cache.end()) {
      if (!std::filesystem::exists(l.mesh_path))
        throw FileError(path + ": " + f + ".mesh: file not found: " + l.mesh_path);
      MeshLoadOptions mo;
      mo.scale = l.scale;
      it = mesh_cache.emplace(key, std::make_shared<const Mesh>(Mesh::load(l.mesh_path, mo))).first;
    }
    l.mesh = it->second;
    links.push_back(std::move(l));
  }
  auto link_index = [&](const Json& v, const std::string& field) {
    std::string n = detail::get_string(v, path, field);
    for (size_t i = 0; i < links.size(); ++i)
      if (links[i].name == n) return static_cast<int>(i);
    throw FormatError(path + ": " + field + ": unknown link '" + n + "'");
  };
  std::vector<Joint> joints;
  const Json jj = j.contains("joints") ? j["joints"] : Json::array();
  if (!jj.is_array()) throw FormatError(path + ": joints: expected a list");
  for (size_t i = 0; i < jj.size(); ++i) {
    const std::string f = "joints[" + std::to_string(i) + "]";
    Joint jt;
    jt.parent = link_index(detail::require(jj[i], "parent", path, f), f + ".parent");
    jt.child = link_index(detail::require(jj[i], "child", path, f), f + ".child");
    if (jj[i].contains("max_bend_deg"))
      jt.max_bend_deg = detail::get_number(jj[i]["max_bend_deg"], path, f + ".max_bend_deg");
    if (jt.max_bend_deg < 0 || jt.max_bend_deg > 180)
      throw FormatError(path + ": " + f + ".max_bend_deg: must lie in [0, 180]");
    joints.push_back(jt);
  }
  const Json& jb = detail::require(j, "base", path, "");
  int base = link_index(detail::require(jb, "link", path, "base"), "base.link");
  Eigen::Vector3d world = detail::get_vec3(detail::require(jb, "world", path, "base"), path, "base.world");
  Arm arm = from_parts(name, std::move(links), std::move(joints), base, world, path);
  return arm;
}

Arm Arm::from_parts(std::string name, std::vector<Link> links, std::vector<Joint> joints,
                    int base_link, Eigen::Vector3d base_world, const std::string& where) {
  Arm a;
  a.name_ = std::move(name);
  a.source_ = where;
  a.links_ = std::move(links);
  a.joints_ = std::move(joints);
  a.base_link_ = base_link;
  a.base_world_ = base_world;
  a.validate_and_index(where);
  return a;
}

void Arm::validate_and_index(const std::string& where) {
  const int n = num_links();
  if (n == 0) throw FormatError(where + ": links: the arm has no links");
  for (int i = 0; i < n; ++i) {
    const Link& l = links_[i];
    const std::string f = where + ": links[" + std::to_string(i) + "]";
    if (l.name.empty()) throw FormatError(f + ".name: empty");
    for (int k = 0; k < i; ++k)
      if (links_[k].name == l.name) throw FormatError(f + ".name: link '" + l.name + "' appears twice");
    if (!l.proximal.allFinite() || !l.distal.allFinite())
      throw FormatError(f + ": proximal/distal must be finite");
    if (l.length() < 1e-9) throw FormatError(f + ": proximal and distal are the same point");
    if (!std::isfinite(l.length())) throw FormatError(f + ": proximal and distal are too far apart (length overflows)");
    if (!l.mesh) throw FormatError(f + ".mesh: no mesh");
  }
  if (base_link_ < 0 || base_link_ >= n) throw FormatError(where + ": base.link: no such link");
  if (!base_world_.allFinite()) throw FormatError(where + ": base.world: must be finite");
  parent_joint_.assign(n, -1);
  child_joints_.assign(n, {});
  for (size_t k = 0; k < joints_.size(); ++k) {
    const Joint& j = joints_[k];
    const std::string f = where + ": joints[" + std::to_string(k) + "]";
    if (j.parent < 0 || j.parent >= n || j.child < 0 || j.child >= n)
      throw FormatError(f + ": names a link that does not exist");
    if (j.parent == j.child) throw FormatError(f + ": a link cannot be its own parent ('" + links_[j.child].name + "')");
    if (!std::isfinite(j.max_bend_deg)) throw FormatError(f + ".max_bend_deg: must be finite");
    if (parent_joint_[j.child] >= 0)
      throw FormatError(f + ".child: link '" + links_[j.child].name + "' has two parents ('" +
                        links_[joints_[parent_joint_[j.child]].parent].name + "' and '" +
                        links_[j.parent].name + "')");
    if (j.child == base_link_)
      throw FormatError(f + ".child: the base link '" + links_[j.child].name + "' cannot have a parent");
    parent_joint_[j.child] = static_cast<int>(k);
    child_joints_[j.parent].push_back(static_cast<int>(k));
  }
  // Breadth-first from the base: every link must be reached exactly once,
  // otherwise the joints hold a cycle or a detached part.
  order_.clear();
  std::vector<char> seen(n, 0);
  order_.push_back(base_link_);
  seen[base_link_] = 1;
  for (size_t q = 0; q < order_.size(); ++q)
    for (int jk : child_joints_[order_[q]]) {
      int c = joints_[jk].child;
      if (seen[c]) throw FormatError(where + ": joints: cycle through link '" + links_[c].name + "'");
      seen[c] = 1;
      order_.push_back(c);
    }
  if (static_cast<int>(order_.size()) != n) {
    // A link never reached: walk up its parents; coming back to it is a
    // cycle, stopping at a parentless link means a part detached from the base.
    for (int i = 0; i < n; ++i) {
      if (seen[i]) continue;
      std::vector<char> on_path(n, 0);
      int k = i;
      while (k >= 0 && !on_path[k]) {
        on_path[k] = 1;
        k = parent_joint_[k] < 0 ? -1 : joints_[parent_joint_[k]].parent;
      }
      if (k >= 0) throw FormatError(where + ": joints: cycle through link '" + links_[k].name + "'");
      throw FormatError(where + ": joints: link '" + links_[i].name +
                        "' is not connected to the base link '" + links_[base_link_].name + "'");
    }
  }
}

int Arm::find_link(const std::string& name) const {
  for (int i = 0; i < num_links(); ++i)
    if (links_[i].name == name) return i;
  return -1;
}

int Arm::parent_link(int link) const {
  int j = parent_joint_[link];
  return j < 0 ? -1 : joints_[j].parent;
}

std::vector<int> Arm::subtree(int link) const {
  std::vector<int> out{link};
  for (size_t q = 0; q < out.size(); ++q)
    for (int jk : child_joints_[out[q]]) out.push_back(joints_[jk].child);
  return out;
}

void Arm::to_json(const std::string& path) const {
  namespace fs = std::filesystem;
  const fs::path dir = fs::absolute(fs::path(detail::dirname(path)));
  Json j;
  j["format"] = "linkarm/1";
  j["name"] = name_;
  j["links"] = Json::array();
  for (const Link& l : links_) {
    fs::path mp = fs::absolute(l.mesh_path);
    std::string rel = fs::relative(mp, dir).generic_string();
    if (rel.rfind("..", 0) == 0) rel = mp.generic_string();
    j["links"].push_back({{"name", l.name}, {"mesh", rel}, {"scale", l.scale},
                          {"proximal", {l.proximal.x(), l.proximal.y(), l.proximal.z()}},
                          {"distal", {l.distal.x(), l.distal.y(), l.distal.z()}}});
  }
  j["joints"] = Json::array();
  for (const Joint& jt : joints_)
    j["joints"].push_back({{"parent", links_[jt.parent].name}, {"child", links_[jt.child].name},
                           {"max_bend_deg", jt.max_bend_deg}});
  j["base"] = {{"link", links_[base_link_].name},
               {"world", {base_world_.x(), base_world_.y(), base_world_.z()}}};
  detail::write_json_file(path, j);
}

}  // namespace linktrack
