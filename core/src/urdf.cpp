// URDF robots as arms: urdfdom parses the file; the links with visual
// geometry become the arm's links, every joint becomes the arm's
// kinematics, and the cone-model view (proximal and distal points, the
// joints between arm links) is derived from the zero posture so that the
// stages that reason about joint points work on both kinds of arm.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include "input_limits.h"
#include "linktrack/arm.h"
#include "linktrack/error.h"

namespace linktrack {

namespace fs = std::filesystem;

namespace {

// urdfdom reports why a file does not parse through console_bridge only:
// the messages are caught for the error (one parse at a time: the handler is global).
class CaptureErrors : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR && first.empty()) first = text;
  }
  std::string first;
};

std::mutex& parse_mutex() {
  static std::mutex m;
  return m;
}

Pose to_pose(const urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  Pose T = Pose::Identity();
  T.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

// package://NAME/rest: under each named folder (as NAME/rest, or rest when
// the folder is the package itself), then the same under the URDF's folder
// and its parents.
std::string resolve_mesh(const std::string& name, const std::string& urdf_path, const std::vector<std::string>& package_dirs,
                         const std::string& where) {
  const std::string urdf_dir = fs::absolute(fs::path(urdf_path)).parent_path().string();
  if (name.rfind("file://", 0) == 0) return name.substr(7);
  if (name.rfind("package://", 0) != 0) return fs::path(name).is_absolute() ? name : (fs::path(urdf_dir) / name).string();
  const std::string rest = name.substr(10);
  const size_t slash = rest.find('/');
  if (slash == std::string::npos || slash == 0) throw FormatError(where + ": '" + name + "': expected package://NAME/PATH");
  const std::string pkg = rest.substr(0, slash), inside = rest.substr(slash + 1);
  std::vector<fs::path> roots;
  for (const std::string& d : package_dirs) roots.emplace_back(d);
  for (fs::path p = urdf_dir; !p.empty(); p = p.parent_path()) {
    roots.push_back(p);
    if (p == p.parent_path()) break;
  }
  for (const fs::path& r : roots) {
    for (const fs::path& c : {r / pkg / inside, r.filename() == pkg ? r / inside : fs::path()})
      if (!c.empty() && fs::is_regular_file(c)) return c.string();
  }
  throw FileError(where + ": '" + name + "': package '" + pkg + "' not found (looked in the folders given and above " + urdf_dir + ")");
}

void append(std::vector<Eigen::Vector3f>& V, std::vector<std::array<int, 3>>& F, const std::vector<Eigen::Vector3f>& v,
            const std::vector<std::array<int, 3>>& f, const Eigen::Affine3d& T) {
  const int base = static_cast<int>(V.size());
  const bool mirrored = T.linear().determinant() < 0;
  for (const Eigen::Vector3f& p : v) V.push_back((T * p.cast<double>()).cast<float>());
  for (const auto& t : f) F.push_back(mirrored ? std::array<int, 3>{base + t[0], base + t[2], base + t[1]}
                                               : std::array<int, 3>{base + t[0], base + t[1], base + t[2]});
}

// A box, a cylinder (along z) and a sphere as closed triangle meshes.
void box(const Eigen::Vector3d& d, std::vector<Eigen::Vector3f>& v, std::vector<std::array<int, 3>>& f) {
  for (int i = 0; i < 8; ++i)
    v.emplace_back(0.5 * d.x() * (i & 1 ? 1 : -1), 0.5 * d.y() * (i & 2 ? 1 : -1), 0.5 * d.z() * (i & 4 ? 1 : -1));
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& s : q) f.push_back({s[0], s[1], s[2]}), f.push_back({s[0], s[2], s[3]});
}

void cylinder(double r, double len, std::vector<Eigen::Vector3f>& v, std::vector<std::array<int, 3>>& f) {
  const int n = 32;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    v.emplace_back(r * std::cos(a), r * std::sin(a), -0.5 * len);
    v.emplace_back(r * std::cos(a), r * std::sin(a), 0.5 * len);
  }
  const int bottom = static_cast<int>(v.size()), top = bottom + 1;
  v.emplace_back(0, 0, -0.5 * len);
  v.emplace_back(0, 0, 0.5 * len);
  for (int i = 0; i < n; ++i) {
    const int a0 = 2 * i, a1 = 2 * i + 1, b0 = 2 * ((i + 1) % n), b1 = b0 + 1;
    f.push_back({a0, b0, b1}), f.push_back({a0, b1, a1});
    f.push_back({bottom, b0, a0}), f.push_back({top, a1, b1});
  }
}

void sphere(double r, std::vector<Eigen::Vector3f>& v, std::vector<std::array<int, 3>>& f) {
  const int rings = 12, seg = 24;
  v.emplace_back(0, 0, -r);
  for (int i = 1; i < rings; ++i) {
    const double t = M_PI * i / rings - M_PI / 2;
    for (int j = 0; j < seg; ++j) {
      const double a = 2 * M_PI * j / seg;
      v.emplace_back(r * std::cos(t) * std::cos(a), r * std::cos(t) * std::sin(a), r * std::sin(t));
    }
  }
  v.emplace_back(0, 0, r);
  const int last = static_cast<int>(v.size()) - 1;
  auto at = [&](int i, int j) { return 1 + (i - 1) * seg + (j % seg); };
  for (int j = 0; j < seg; ++j) {
    f.push_back({0, at(1, j + 1), at(1, j)});
    f.push_back({last, at(rings - 1, j), at(rings - 1, j + 1)});
    for (int i = 1; i + 1 < rings; ++i)
      f.push_back({at(i, j), at(i, j + 1), at(i + 1, j + 1)}), f.push_back({at(i, j), at(i + 1, j + 1), at(i + 1, j)});
  }
}

// Every visual of one link as one mesh in the link frame.
std::shared_ptr<const Mesh> link_mesh(const urdf::Link& link, const std::string& path, const std::vector<std::string>& package_dirs,
                                      std::string& first_file) {
  std::vector<Eigen::Vector3f> V;
  std::vector<std::array<int, 3>> F;
  std::vector<urdf::VisualSharedPtr> visuals = link.visual_array;
  if (visuals.empty() && link.visual) visuals.push_back(link.visual);
  for (const auto& vis : visuals) {
    if (!vis || !vis->geometry) continue;
    const std::string where = path + ": link '" + link.name + "'";
    Eigen::Affine3d T(to_pose(vis->origin).matrix());
    std::vector<Eigen::Vector3f> v;
    std::vector<std::array<int, 3>> f;
    switch (vis->geometry->type) {
      case urdf::Geometry::MESH: {
        const auto& m = static_cast<const urdf::Mesh&>(*vis->geometry);
        const std::string file = resolve_mesh(m.filename, path, package_dirs, where);
        const std::string ext = lower_ext(file);
        if (ext != ".stl" && ext != ".obj" && ext != ".gltf" && ext != ".glb")
          throw FormatError(where + ": mesh '" + m.filename + "': cannot load '" + ext + "' files (STL, OBJ, glTF or GLB)");
        if (!fs::exists(file)) throw FileError(where + ": mesh '" + m.filename + "': file not found: " + file);
        if (first_file.empty()) first_file = file;
        const Eigen::Vector3d s(m.scale.x, m.scale.y, m.scale.z);
        if (!s.allFinite() || s.cwiseAbs().minCoeff() <= 0)
          throw FormatError(where + ": mesh '" + m.filename + "': scale must be finite and non-zero");
        const Mesh mesh = Mesh::load(file);
        v = mesh.vertices();
        for (const Triangle& t : mesh.triangles()) f.push_back(t.v);
        T = T * Eigen::Scaling(s);
        break;
      }
      case urdf::Geometry::BOX: {
        const auto& b = static_cast<const urdf::Box&>(*vis->geometry);
        box({b.dim.x, b.dim.y, b.dim.z}, v, f);
        break;
      }
      case urdf::Geometry::CYLINDER: {
        const auto& c = static_cast<const urdf::Cylinder&>(*vis->geometry);
        cylinder(c.radius, c.length, v, f);
        break;
      }
      case urdf::Geometry::SPHERE:
        sphere(static_cast<const urdf::Sphere&>(*vis->geometry).radius, v, f);
        break;
    }
    append(V, F, v, f, T);
  }
  if (F.empty()) return nullptr;
  if (first_file.empty()) first_file = path;
  return std::make_shared<const Mesh>(Mesh::from_indexed(V, F, path + ": link '" + link.name + "'"));
}

}  // namespace

Arm Arm::from_urdf(const std::string& path, const std::vector<std::string>& package_dirs) {
  if (fs::is_directory(path)) throw FileError(path + ": is a directory, not a URDF file");
  const std::string text = detail::read_regular_file(path, "URDF file");
  // urdfdom's XML reader recurses per element: the structure is checked first.
  detail::check_xml_structure(text, path);
  urdf::ModelInterfaceSharedPtr model;
  std::string why;
  {
    std::lock_guard<std::mutex> lock(parse_mutex());
    CaptureErrors capture;
    console_bridge::useOutputHandler(&capture);
    try {
      model = urdf::parseURDF(text);
    } catch (const std::exception& e) {
      capture.first = e.what();
      model.reset();
    }
    console_bridge::restorePreviousOutputHandler();
    why = capture.first;
  }
  if (!model || !model->getRoot()) throw FormatError(path + ": not a valid URDF robot: " + (why.empty() ? "it does not parse" : why));

  // Frames breadth-first from the root; arm links are the frames with geometry.
  std::vector<KinematicFrame> frames;
  std::vector<KinematicJoint> joints;
  std::vector<Link> links;
  std::vector<urdf::LinkConstSharedPtr> queue{model->getRoot()};
  std::map<std::string, int> frame_of;
  for (size_t i = 0; i < queue.size(); ++i) {
    const urdf::Link& ul = *queue[i];
    if (frame_of.count(ul.name)) throw FormatError(path + ": link '" + ul.name + "': reached twice (the joints form a cycle)");
    const int f = static_cast<int>(frames.size());
    frame_of[ul.name] = f;
    KinematicFrame fr;
    fr.name = ul.name;
    if (ul.parent_joint) {
      const urdf::Joint& uj = *ul.parent_joint;
      KinematicJoint j;
      j.name = uj.name;
      const std::string where = path + ": joint '" + uj.name + "'";
      switch (uj.type) {
        case urdf::Joint::FIXED: j.type = JointType::Fixed; break;
        case urdf::Joint::REVOLUTE: j.type = JointType::Revolute; break;
        case urdf::Joint::CONTINUOUS: j.type = JointType::Continuous; break;
        case urdf::Joint::PRISMATIC: j.type = JointType::Prismatic; break;
        case urdf::Joint::FLOATING: throw FormatError(where + ": type 'floating' is not supported (revolute, continuous, prismatic or fixed)");
        case urdf::Joint::PLANAR: throw FormatError(where + ": type 'planar' is not supported (revolute, continuous, prismatic or fixed)");
        default: throw FormatError(where + ": unknown joint type (revolute, continuous, prismatic or fixed)");
      }
      auto pit = frame_of.find(uj.parent_link_name);
      if (pit == frame_of.end()) throw FormatError(where + ": parent link '" + uj.parent_link_name + "' is not above it");
      j.parent = pit->second;
      j.child = f;
      j.origin = to_pose(uj.parent_to_joint_origin_transform);
      j.axis = Eigen::Vector3d(uj.axis.x, uj.axis.y, uj.axis.z);
      if (j.type != JointType::Fixed && !(j.axis.norm() > 1e-9)) throw FormatError(where + ": axis: must be a non-zero vector");
      if (j.type == JointType::Revolute || j.type == JointType::Prismatic) {
        if (!uj.limits) throw FormatError(where + ": a " + std::string(to_string(j.type)) + " joint needs <limit lower=... upper=...>");
        j.lower = uj.limits->lower;
        j.upper = uj.limits->upper;
      }
      fr.joint = static_cast<int>(joints.size());
      joints.push_back(j);
    }
    std::string file;
    std::shared_ptr<const Mesh> mesh = link_mesh(ul, path, package_dirs, file);
    if (mesh) {
      fr.link = static_cast<int>(links.size());
      Link l;
      l.name = ul.name;
      l.mesh_path = file;
      l.mesh = mesh;
      links.push_back(l);
    }
    frames.push_back(fr);
    for (const auto& c : ul.child_links) queue.push_back(c);
  }
  if (links.empty()) throw FormatError(path + ": no link has visual geometry: nothing to track");
  auto kin = std::make_shared<Kinematics>(frames, joints, static_cast<int>(links.size()), path);
  kin->set_root_is_world(frames[0].name == "world");

  // The cone-model view at the zero posture (root at the world origin).
  const Eigen::VectorXd q0 = Eigen::VectorXd::Zero(kin->num_dofs()).cwiseMax(kin->lower()).cwiseMin(kin->upper());
  const std::vector<Pose> F = kin->frame_poses(Pose::Identity(), q0);
  const int n = static_cast<int>(links.size());
  std::vector<Eigen::Vector3d> prox_world(n);
  for (int l = 0; l < n; ++l) {
    // The proximal point: the origin of the first moving joint below the
    // parent link (the top of the link's joint group); the link frame's
    // origin for a link bolted on.
    Eigen::Vector3d p = F[kin->link_frame(l)].translation();
    for (int f = kin->link_frame(l); frames[f].joint >= 0;) {
      const KinematicJoint& j = joints[frames[f].joint];
      if (j.type != JointType::Fixed) p = (F[j.parent] * j.origin).translation();
      f = j.parent;
      if (frames[f].link >= 0) break;
    }
    prox_world[l] = p;
    links[l].proximal = F[kin->link_frame(l)].inverse() * p;
  }
  std::vector<std::vector<int>> child_links(n);
  int base = -1;
  for (int l = 0; l < n; ++l) {
    const int p = kin->parent_link(l);
    if (p >= 0) {
      child_links[p].push_back(l);
    } else if (base >= 0) {
      throw FormatError(path + ": links '" + links[base].name + "' and '" + links[l].name +
                        "' both hang from the root with no link with geometry above them: the arm needs one base link");
    } else {
      base = l;
    }
  }
  std::vector<Joint> arm_joints;
  for (int l = 0; l < n; ++l) {
    const Pose T_link_world = F[kin->link_frame(l)].inverse();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int c : child_links[l]) d += T_link_world * prox_world[c];
    if (!child_links[l].empty()) d /= static_cast<double>(child_links[l].size());
    if (child_links[l].empty() || (d - links[l].proximal).norm() < 1e-6) {
      // A free end: as far along the mesh as it reaches from the proximal point towards its centre.
      Eigen::Vector3d u = links[l].mesh->centre().cast<double>() - links[l].proximal;
      if (u.norm() < 1e-9) u = Eigen::Vector3d::UnitZ();
      u.normalize();
      double reach = 0;
      for (const Eigen::Vector3f& v : links[l].mesh->vertices()) reach = std::max(reach, (v.cast<double>() - links[l].proximal).dot(u));
      d = links[l].proximal + std::max(reach, 1e-3) * u;
    }
    links[l].distal = d;
    const int p = kin->parent_link(l);
    if (p < 0) continue;
    Joint j;
    j.parent = p;
    j.child = l;
    double bend = 0;
    for (int k : kin->group_dofs(l)) {
      const KinematicJoint& kj = kin->dof(k);
      if (kj.type == JointType::Prismatic) continue;
      bend += std::isfinite(kj.lower) ? std::max(std::abs(kj.lower), std::abs(kj.upper)) * 180.0 / M_PI : 180.0;
    }
    j.max_bend_deg = std::min(bend, 180.0);
    arm_joints.push_back(j);
  }
  Arm arm = from_parts(model->getName().empty() ? "robot" : model->getName(), std::move(links), std::move(arm_joints), base,
                       prox_world[base], path);
  arm.kinematics_ = std::move(kin);
  return arm;
}

Arm Arm::load(const std::string& path, const std::vector<std::string>& package_dirs) {
  if (lower_ext(path) == ".urdf") return from_urdf(path, package_dirs);
  return from_json(path);
}

}  // namespace linktrack
