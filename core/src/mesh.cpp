#include "linktrack/mesh.h"

#include <tiny_gltf.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <unordered_map>

#include "linktrack/error.h"

namespace linktrack {

namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw FileError(path + ": cannot open mesh file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string extension(const std::string& path) {
  auto dot = path.find_last_of('.');
  if (dot == std::string::npos) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

void check_finite(const Eigen::Vector3f& p, const std::string& where) {
  if (!p.allFinite()) throw FormatError(where + ": vertex coordinate is NaN or Inf");
}

// --- STL -------------------------------------------------------------------

std::vector<Eigen::Vector3f> parse_stl_binary(const std::string& data, const std::string& path) {
  if (data.size() < 84)
    throw FormatError(path + ": truncated binary STL: " + std::to_string(data.size()) +
                      " bytes, the 84-byte header alone is longer");
  uint32_t n = 0;
  std::memcpy(&n, data.data() + 80, 4);
  const uint64_t need = 84ull + 50ull * n;
  if (data.size() < need) {
    const uint64_t held = (data.size() - 84) / 50;
    if ((data.size() - 84) % 50 != 0)
      throw FormatError(path + ": truncated binary STL: header announces " + std::to_string(n) +
                        " triangles (" + std::to_string(need) + " bytes) but the file ends after " +
                        std::to_string(data.size()) + " bytes, inside triangle " +
                        std::to_string(held));
    throw FormatError(path + ": binary STL header announces " + std::to_string(n) +
                      " triangles but the file holds " + std::to_string(held));
  }
  std::vector<Eigen::Vector3f> corners;
  corners.reserve(3 * n);
  for (uint32_t i = 0; i < n; ++i) {
    const char* rec = data.data() + 84 + 50ull * i;
    for (int k = 0; k < 3; ++k) {
      float xyz[3];
      std::memcpy(xyz, rec + 12 + 12 * k, 12);
      Eigen::Vector3f p(xyz[0], xyz[1], xyz[2]);
      check_finite(p, path + ": triangle " + std::to_string(i));
      corners.push_back(p);
    }
  }
  return corners;
}

std::vector<Eigen::Vector3f> parse_stl_ascii(const std::string& data, const std::string& path) {
  std::istringstream in(data);
  std::vector<Eigen::Vector3f> corners;
  std::string line;
  int line_no = 0;
  enum { kTop, kFacet, kLoop } state = kTop;
  int loop_vertices = 0;
  auto fail = [&](const std::string& what) {
    throw FormatError(path + ": line " + std::to_string(line_no) + ": " + what);
  };
  bool saw_solid = false, saw_end = false;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word)) continue;
    std::transform(word.begin(), word.end(), word.begin(), [](unsigned char c) { return std::tolower(c); });
    if (word == "solid") {
      if (state != kTop) fail("'solid' inside a facet");
      saw_solid = true;
    } else if (word == "facet") {
      if (state != kTop) fail("expected 'endfacet' before a new 'facet'");
      state = kFacet;
    } else if (word == "outer") {
      if (state != kFacet) fail("'outer loop' outside a facet");
      state = kLoop;
      loop_vertices = 0;
    } else if (word == "vertex") {
      if (state != kLoop) fail("'vertex' outside 'outer loop'");
      std::string sx, sy, sz;
      if (!(ls >> sx >> sy >> sz)) fail("vertex needs three coordinates");
      Eigen::Vector3f p;
      try {
        size_t used = 0;
        p.x() = std::stof(sx, &used);
        if (used != sx.size()) throw std::invalid_argument(sx);
        p.y() = std::stof(sy, &used);
        if (used != sy.size()) throw std::invalid_argument(sy);
        p.z() = std::stof(sz, &used);
        if (used != sz.size()) throw std::invalid_argument(sz);
      } catch (const std::out_of_range&) {
        fail("vertex coordinate is out of range");
      } catch (const std::invalid_argument&) {
        fail("vertex coordinate is not a number");
      }
      check_finite(p, path + ": line " + std::to_string(line_no));
      corners.push_back(p);
      ++loop_vertices;
    } else if (word == "endloop") {
      if (state != kLoop) fail("'endloop' without 'outer loop'");
      if (loop_vertices != 3)
        fail("a facet needs 3 vertices, found " + std::to_string(loop_vertices));
      state = kFacet;
    } else if (word == "endfacet") {
      if (state == kLoop) fail("missing 'endloop' before 'endfacet'");
      if (state != kFacet) fail("'endfacet' without 'facet'");
      state = kTop;
    } else if (word == "endsolid") {
      if (state == kLoop) fail("missing 'endloop' before 'endsolid'");
      if (state == kFacet) fail("missing 'endfacet' before 'endsolid'");
      saw_end = true;
      break;
    } else {
      fail("unexpected '" + word + "'");
    }
  }
  if (!saw_solid) throw FormatError(path + ": ASCII STL does not start with 'solid'");
  if (state == kLoop) fail("file ends inside a facet: missing 'endloop'");
  if (state == kFacet) fail("file ends inside a facet: missing 'endfacet'");
  if (!saw_end) fail("file ends without 'endsolid'");
  return corners;
}

bool looks_like_ascii_stl(const std::string& data) {
  size_t i = 0;
  while (i < data.size() && std::isspace(static_cast<unsigned char>(data[i]))) ++i;
  if (data.compare(i, 5, "solid") != 0) return false;
  // Binary files may start with "solid" too: a binary STL of the announced size wins.
  if (data.size() >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, data.data() + 80, 4);
    if (data.size() == 84ull + 50ull * n) return false;
  }
  const std::string head = data.substr(0, std::min<size_t>(data.size(), 4096));
  return head.find("facet") != std::string::npos || head.find("endsolid") != std::string::npos;
}

// --- OBJ -------------------------------------------------------------------

void parse_obj(const std::string& data, const std::string& path,
               std::vector<Eigen::Vector3f>& vertices, std::vector<std::array<int, 3>>& faces) {
  std::istringstream in(data);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word) || word[0] == '#') continue;
    const std::string where = path + ": line " + std::to_string(line_no);
    if (word == "v") {
      Eigen::Vector3f p;
      if (!(ls >> p.x() >> p.y() >> p.z())) throw FormatError(where + ": 'v' needs three numbers");
      check_finite(p, where);
      vertices.push_back(p);
    } else if (word == "f") {
      std::vector<int> idx;
      std::string tok;
      while (ls >> tok) {
        int k = 0;
        try {
          k = std::stoi(tok.substr(0, tok.find('/')));
        } catch (const std::exception&) {
          throw FormatError(where + ": face index '" + tok + "' is not a number");
        }
        if (k < 0) k = static_cast<int>(vertices.size()) + k + 1;
        if (k < 1 || k > static_cast<int>(vertices.size()))
          throw FormatError(where + ": face index " + tok + " names no vertex");
        idx.push_back(k - 1);
      }
      if (idx.size() < 3) throw FormatError(where + ": a face needs at least 3 vertices");
      for (size_t j = 1; j + 1 < idx.size(); ++j) faces.push_back({idx[0], idx[j], idx[j + 1]});
    }
  }
}

// --- glTF ------------------------------------------------------------------

Eigen::Matrix4d node_matrix(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[c * 4 + r];  // column-major
    return M;
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) T.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
  if (n.scale.size() == 3) T.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return T.matrix();
}

void parse_gltf(const std::string& path, std::vector<Eigen::Vector3f>& vertices,
                std::vector<std::array<int, 3>>& faces) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  bool ok = extension(path) == "glb" ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                                     : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) throw FormatError(path + ": glTF: " + (err.empty() ? "cannot be read" : err));

  auto read_accessor = [&](int index, const std::string& what) {
    if (index < 0 || index >= static_cast<int>(model.accessors.size()))
      throw FormatError(path + ": glTF " + what + " accessor " + std::to_string(index) + " does not exist");
    return model.accessors[index];
  };

  std::function<void(int, const Eigen::Matrix4d&)> visit = [&](int ni, const Eigen::Matrix4d& parent) {
    const tinygltf::Node& node = model.nodes.at(ni);
    const Eigen::Matrix4d M = parent * node_matrix(node);
    if (node.mesh >= 0) {
      const tinygltf::Mesh& mesh = model.meshes.at(node.mesh);
      for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
        const auto& prim = mesh.primitives[pi];
        const std::string where = path + ": mesh '" + mesh.name + "' primitive " + std::to_string(pi);
        if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;
        auto it = prim.attributes.find("POSITION");
        if (it == prim.attributes.end()) throw FormatError(where + ": no POSITION attribute");
        const auto acc = read_accessor(it->second, "POSITION");
        if (acc.type != TINYGLTF_TYPE_VEC3 || acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
          throw FormatError(where + ": POSITION must be float VEC3");
        const auto& view = model.bufferViews.at(acc.bufferView);
        const auto& buf = model.buffers.at(view.buffer);
        const size_t stride = view.byteStride ? view.byteStride : 12;
        const size_t base = view.byteOffset + acc.byteOffset;
        if (base + stride * (acc.count ? acc.count - 1 : 0) + 12 > buf.data.size())
          throw FormatError(where + ": POSITION runs past the end of its buffer");
        const int first = static_cast<int>(vertices.size());
        for (size_t i = 0; i < acc.count; ++i) {
          float xyz[3];
          std::memcpy(xyz, buf.data.data() + base + stride * i, 12);
          Eigen::Vector4d p = M * Eigen::Vector4d(xyz[0], xyz[1], xyz[2], 1.0);
          Eigen::Vector3f q = p.head<3>().cast<float>();
          check_finite(q, where);
          vertices.push_back(q);
        }
        std::vector<int> idx;
        if (prim.indices >= 0) {
          const auto ia = read_accessor(prim.indices, "index");
          const auto& iv = model.bufferViews.at(ia.bufferView);
          const auto& ib = model.buffers.at(iv.buffer);
          const size_t ibase = iv.byteOffset + ia.byteOffset;
          const size_t comp = tinygltf::GetComponentSizeInBytes(ia.componentType);
          const size_t istride = iv.byteStride ? iv.byteStride : comp;
          if (ibase + istride * (ia.count ? ia.count - 1 : 0) + comp > ib.data.size())
            throw FormatError(where + ": indices run past the end of their buffer");
          for (size_t i = 0; i < ia.count; ++i) {
            const unsigned char* p = ib.data.data() + ibase + istride * i;
            uint32_t k = 0;
            if (comp == 1) k = *p;
            else if (comp == 2) { uint16_t s; std::memcpy(&s, p, 2); k = s; }
            else { std::memcpy(&k, p, 4); }
            if (k >= acc.count) throw FormatError(where + ": index " + std::to_string(k) + " names no vertex");
            idx.push_back(first + static_cast<int>(k));
          }
        } else {
          for (size_t i = 0; i < acc.count; ++i) idx.push_back(first + static_cast<int>(i));
        }
        for (size_t i = 0; i + 2 < idx.size(); i += 3) faces.push_back({idx[i], idx[i + 1], idx[i + 2]});
      }
    }
    for (int c : node.children) visit(c, M);
  };
  std::vector<int> roots;
  if (!model.scenes.empty()) {
    int s = model.defaultScene >= 0 ? model.defaultScene : 0;
    roots = model.scenes[s].nodes;
  } else {
    for (size_t i = 0; i < model.nodes.size(); ++i) roots.push_back(static_cast<int>(i));
  }
  for (int r : roots) visit(r, Eigen::Matrix4d::Identity());
}

// --- welding -----------------------------------------------------------------

struct CellHash {
  size_t operator()(const std::array<int64_t, 3>& c) const {
    return static_cast<size_t>(c[0] * 73856093LL ^ c[1] * 19349663LL ^ c[2] * 83492791LL);
  }
};

// Merges vertices closer than `tol`; returns the new index of each input vertex.
std::vector<int> weld(const std::vector<Eigen::Vector3f>& in, float tol,
                      std::vector<Eigen::Vector3f>& out) {
  std::unordered_map<std::array<int64_t, 3>, std::vector<int>, CellHash> grid;
  std::vector<int> remap(in.size());
  const float cell = tol > 0 ? tol : 1e-12f;
  for (size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3f& p = in[i];
    std::array<int64_t, 3> c{static_cast<int64_t>(std::floor(p.x() / cell)),
                             static_cast<int64_t>(std::floor(p.y() / cell)),
                             static_cast<int64_t>(std::floor(p.z() / cell))};
    int found = -1;
    for (int dx = -1; dx <= 1 && found < 0; ++dx)
      for (int dy = -1; dy <= 1 && found < 0; ++dy)
        for (int dz = -1; dz <= 1 && found < 0; ++dz) {
          auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (int j : it->second)
            if ((out[j] - p).norm() <= tol) { found = j; break; }
        }
    if (found < 0) {
      found = static_cast<int>(out.size());
      out.push_back(p);
      grid[c].push_back(found);
    }
    remap[i] = found;
  }
  return remap;
}

}  // namespace

Mesh Mesh::load(const std::string& path, const MeshLoadOptions& options) {
  std::error_code ec;  // a folder opens as an empty file on Linux: say what it is
  if (std::filesystem::is_directory(path, ec)) throw FileError(path + ": is a directory, not a mesh file");
  const std::string ext = extension(path);
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> faces;
  if (ext == "gltf" || ext == "glb") {
    { std::ifstream probe(path); if (!probe) throw FileError(path + ": cannot open mesh file"); }
    parse_gltf(path, vertices, faces);
    return from_indexed(vertices, faces, path, options);
  }
  const std::string data = read_file(path);
  if (ext == "obj") {
    parse_obj(data, path, vertices, faces);
    return from_indexed(vertices, faces, path, options);
  }
  if (ext != "stl" && ext != "")
    throw FormatError(path + ": unknown mesh format '." + ext + "' (STL, glTF/GLB or OBJ)");
  std::vector<Eigen::Vector3f> corners =
      looks_like_ascii_stl(data) ? parse_stl_ascii(data, path) : parse_stl_binary(data, path);
  return from_triangles(corners, path, options);
}

Mesh Mesh::from_triangles(const std::vector<Eigen::Vector3f>& corners, const std::string& where,
                          const MeshLoadOptions& options) {
  std::vector<std::array<int, 3>> faces(corners.size() / 3);
  for (size_t i = 0; i < faces.size(); ++i)
    faces[i] = {static_cast<int>(3 * i), static_cast<int>(3 * i + 1), static_cast<int>(3 * i + 2)};
  return from_indexed(corners, faces, where, options);
}

Mesh Mesh::from_indexed(const std::vector<Eigen::Vector3f>& vertices,
                        const std::vector<std::array<int, 3>>& faces, const std::string& where,
                        const MeshLoadOptions& options) {
  if (faces.empty()) throw FormatError(where + ": mesh is empty (no triangles)");
  if (!(options.scale > 0) || !std::isfinite(options.scale))
    throw FormatError(where + ": scale must be a positive number");
  Mesh m;
  m.source_ = where;
  std::vector<Eigen::Vector3f> scaled(vertices.size());
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
  for (size_t i = 0; i < vertices.size(); ++i) {
    check_finite(vertices[i], where);
    scaled[i] = vertices[i] * static_cast<float>(options.scale);
    lo = lo.cwiseMin(scaled[i]);
    hi = hi.cwiseMax(scaled[i]);
  }
  for (const auto& f : faces)
    for (int k : f)
      if (k < 0 || k >= static_cast<int>(vertices.size()))
        throw FormatError(where + ": face index " + std::to_string(k) + " names no vertex");
  const float tol = static_cast<float>(options.weld_tolerance) * (hi - lo).norm();
  std::vector<int> remap = weld(scaled, tol, m.vertices_);
  std::vector<std::array<int, 3>> welded;
  welded.reserve(faces.size());
  for (const auto& f : faces) welded.push_back({remap[f[0]], remap[f[1]], remap[f[2]]});
  m.build_tables(welded);
  if (m.triangles_.empty()) throw FormatError(where + ": mesh is empty (every triangle has zero area)");
  return m;
}

void Mesh::build_tables(const std::vector<std::array<int, 3>>& faces) {
  bbox_min_ = Eigen::Vector3f::Constant(INFINITY);
  bbox_max_ = -bbox_min_;
  // Only vertices used by a kept triangle count for the box and diameter.
  std::vector<char> used(vertices_.size(), 0);
  for (const auto& f : faces) {
    const Eigen::Vector3f &a = vertices_[f[0]], &b = vertices_[f[1]], &c = vertices_[f[2]];
    Eigen::Vector3f n = (b - a).cross(c - a);
    const float area2 = n.norm();
    const float scale2 = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2] || !(area2 > 1e-12f * scale2)) {
      ++degenerate_;
      continue;
    }
    triangles_.push_back({n / area2, f});
    for (int k : f) used[k] = 1;
  }
  std::vector<Eigen::Vector3f> pts;
  for (size_t i = 0; i < vertices_.size(); ++i)
    if (used[i]) {
      bbox_min_ = bbox_min_.cwiseMin(vertices_[i]);
      bbox_max_ = bbox_max_.cwiseMax(vertices_[i]);
      pts.push_back(vertices_[i]);
    }
  // Diameter: exact O(n^2) for the vertex counts of link models (a few thousand).
  double d2 = 0;
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j) d2 = std::max(d2, double((pts[i] - pts[j]).squaredNorm()));
  diameter_ = std::sqrt(d2);

  std::unordered_map<uint64_t, int> edge_index;
  std::vector<std::vector<int>> edge_faces;
  for (size_t t = 0; t < triangles_.size(); ++t) {
    const auto& v = triangles_[t].v;
    for (int k = 0; k < 3; ++k) {
      int a = v[k], b = v[(k + 1) % 3];
      uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | static_cast<uint32_t>(std::max(a, b));
      auto [it, inserted] = edge_index.emplace(key, static_cast<int>(segments_.size()));
      if (inserted) {
        Segment s;
        s.v0 = a;
        s.v1 = b;
        s.midpoint = 0.5f * (vertices_[a] + vertices_[b]);
        segments_.push_back(s);
        edge_faces.emplace_back();
      }
      edge_faces[it->second].push_back(static_cast<int>(t));
    }
  }
  for (size_t e = 0; e < segments_.size(); ++e) {
    Segment& s = segments_[e];
    const auto& fs = edge_faces[e];
    s.face_count = static_cast<int>(fs.size());
    s.f0 = fs[0];
    s.n0 = triangles_[fs[0]].normal;
    if (fs.size() >= 2) {
      s.f1 = fs[1];
      s.n1 = triangles_[fs[1]].normal;
      s.dihedral_deg = static_cast<float>(
          std::acos(std::clamp(double(s.n0.dot(s.n1)), -1.0, 1.0)) * 180.0 / M_PI);
    } else {
      s.n1 = s.n0;
    }
    if (fs.size() >= 3) non_manifold_.push_back(static_cast<int>(e));
  }
  order_segments_into_chains();
}

void Mesh::order_segments_into_chains() {
  const int n = static_cast<int>(segments_.size());
  std::vector<std::vector<int>> at_vertex(vertices_.size());
  for (int e = 0; e < n; ++e) {
    at_vertex[segments_[e].v0].push_back(e);
    at_vertex[segments_[e].v1].push_back(e);
  }
  std::vector<char> done(n, 0);
  std::vector<Segment> ordered;
  ordered.reserve(n);
  const auto crease_class = [&](const Segment& s) { return s.face_count != 2 ? 2 : (s.dihedral_deg > 20.f ? 1 : 0); };
  // Walks from vertex `v` along the straightest unused segment of the same class.
  const auto next_from = [&](int v, const Eigen::Vector3f& dir, int cls) {
    int best = -1;
    float best_dot = -2.f;
    for (int e : at_vertex[v]) {
      if (done[e] || crease_class(segments_[e]) != cls) continue;
      const Segment& s = segments_[e];
      int other = s.v0 == v ? s.v1 : s.v0;
      float d = (vertices_[other] - vertices_[v]).normalized().dot(dir);
      if (d > best_dot) best_dot = d, best = e;
    }
    return best;
  };
  // Seeds in class order (border/non-manifold, creases, smooth) so that the
  // outlines that matter come first and stay long.
  for (int cls : {2, 1, 0}) {
    for (int seed = 0; seed < n; ++seed) {
      if (done[seed] || crease_class(segments_[seed]) != cls) continue;
      std::vector<Segment> chain{segments_[seed]};
      done[seed] = 1;
      // forward from v1
      for (;;) {
        const Segment& last = chain.back();
        Eigen::Vector3f dir = (vertices_[last.v1] - vertices_[last.v0]).normalized();
        int e = next_from(last.v1, dir, cls);
        if (e < 0) break;
        done[e] = 1;
        Segment s = segments_[e];
        if (s.v0 != last.v1) std::swap(s.v0, s.v1);
        chain.push_back(s);
      }
      // backward from the seed's v0
      std::vector<Segment> back;
      for (;;) {
        const Segment& first = back.empty() ? chain.front() : back.back();
        Eigen::Vector3f dir = (vertices_[first.v0] - vertices_[first.v1]).normalized();
        int e = next_from(first.v0, dir, cls);
        if (e < 0) break;
        done[e] = 1;
        Segment s = segments_[e];
        if (s.v1 != first.v0) std::swap(s.v0, s.v1);
        back.push_back(s);
      }
      ordered.insert(ordered.end(), back.rbegin(), back.rend());
      ordered.insert(ordered.end(), chain.begin(), chain.end());
    }
  }
  // Re-index the non-manifold list to the new order.
  non_manifold_.clear();
  for (int e = 0; e < n; ++e)
    if (ordered[e].face_count >= 3) non_manifold_.push_back(e);
  segments_ = std::move(ordered);
}

void Mesh::write_stl(const std::string& path) const {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw FileError(path + ": cannot write mesh file");
  char header[80] = "linktrack binary STL";
  f.write(header, 80);
  const uint32_t n = static_cast<uint32_t>(triangles_.size());
  f.write(reinterpret_cast<const char*>(&n), 4);
  for (const Triangle& t : triangles_) {
    float rec[12];
    for (int k = 0; k < 3; ++k) rec[k] = t.normal[k];
    for (int v = 0; v < 3; ++v)
      for (int k = 0; k < 3; ++k) rec[3 + 3 * v + k] = vertices_[t.v[v]][k];
    f.write(reinterpret_cast<const char*>(rec), sizeof rec);
    const uint16_t attr = 0;
    f.write(reinterpret_cast<const char*>(&attr), 2);
  }
  if (!f) throw FileError(path + ": write failed");
}

}  // namespace linktrack
