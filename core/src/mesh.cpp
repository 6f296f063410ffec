#include "linktrack/mesh.h"

#include <meshoptimizer.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <limits>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <unordered_map>

#include "input_limits.h"
#include "json_util.h"
#include "linktrack/error.h"

namespace linktrack {

namespace {

std::string read_file(const std::string& path) { return detail::read_regular_file(path, "mesh file"); }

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
      if (!p.allFinite()) check_finite(p, path + ": triangle " + std::to_string(i));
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

// The whole token is one number ("0abc" and "" are not).
bool parse_number(const std::string& tok, float& out) {
  if (tok.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(tok.c_str(), &end);
  if (end != tok.c_str() + tok.size() || errno == ERANGE) return false;
  out = static_cast<float>(x);
  return std::isfinite(out);
}

// An OBJ index: optional sign and digits only ("1.9" and "1abc" are not).
bool parse_index(const std::string& tok, long long& out) {
  if (tok.empty()) return false;
  size_t i = tok[0] == '-' || tok[0] == '+' ? 1 : 0;
  if (i >= tok.size() || tok.size() - i > 12) return false;
  for (size_t k = i; k < tok.size(); ++k)
    if (!std::isdigit(static_cast<unsigned char>(tok[k]))) return false;
  out = std::stoll(tok);
  return true;
}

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
    const auto where = [&] { return path + ": line " + std::to_string(line_no); };
    if (word == "v") {
      // x y z, then an optional w or r g b: all numbers.
      std::vector<float> xs;
      std::string tok;
      while (ls >> tok) {
        float x = 0;
        if (!parse_number(tok, x))
          throw FormatError(where() + ": vertex coordinate '" + tok + "' is not a finite number");
        xs.push_back(x);
      }
      if (xs.size() < 3) throw FormatError(where() + ": 'v' needs three numbers");
      if (vertices.size() >= static_cast<size_t>(std::numeric_limits<int>::max()))
        throw FormatError(where() + ": too many vertices");
      vertices.emplace_back(xs[0], xs[1], xs[2]);
    } else if (word == "f") {
      std::vector<int> idx;
      std::string tok;
      while (ls >> tok) {
        // v, v/vt, v//vn or v/vt/vn; only v is used, but each part must be an index.
        long long k = 0;
        const size_t s1 = tok.find('/');
        const std::string v = tok.substr(0, s1);
        bool ok = parse_index(v, k);
        if (ok && s1 != std::string::npos) {
          const size_t s2 = tok.find('/', s1 + 1);
          const std::string vt = tok.substr(s1 + 1, s2 == std::string::npos ? std::string::npos : s2 - s1 - 1);
          const std::string vn = s2 == std::string::npos ? "" : tok.substr(s2 + 1);
          long long unused = 0;
          ok = (vt.empty() ? s2 != std::string::npos : parse_index(vt, unused)) &&
               (s2 == std::string::npos || parse_index(vn, unused));
        }
        if (!ok) throw FormatError(where() + ": face index '" + tok + "' is not an OBJ index (v, v/vt, v//vn or v/vt/vn)");
        if (k < 0) k = static_cast<long long>(vertices.size()) + k + 1;
        if (k < 1 || k > static_cast<long long>(vertices.size()))
          throw FormatError(where() + ": face index " + tok + " names no vertex");
        idx.push_back(static_cast<int>(k - 1));
      }
      if (idx.size() < 3) throw FormatError(where() + ": a face needs at least 3 vertices");
      for (size_t j = 1; j + 1 < idx.size(); ++j) faces.push_back({idx[0], idx[j], idx[j + 1]});
    }
  }
}

// --- glTF ------------------------------------------------------------------

// How far a node's rotation may be from a rotation: quaternion length and the
// cosine between the columns of its matrix (glTF allows no shear).
constexpr double kGltfRotationTolerance = 1e-3;
// Vertices (and triangles) a glTF scene may instance in all: memory, not any
// real model, is the limit.
constexpr size_t kMaxGltfVertices = size_t(1) << 25;

// Only regular files and no shell expansion of paths: a buffer's uri must not
// name /dev/zero (endless read) or be expanded by wordexp.
bool gltf_file_exists(const std::string& path, void*) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}
std::string gltf_expand_path(const std::string& path, void*) { return path; }
bool gltf_read_file(std::vector<unsigned char>* out, std::string* err, const std::string& path, void*) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    if (err) *err += "not a regular file: " + path + "\n";
    return false;
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    if (err) *err += "cannot open " + path + "\n";
    return false;
  }
  out->assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  return true;
}
bool gltf_write_file(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "writing is not supported\n";
  return false;
}
// Images are not needed for the geometry: skip decoding them.
bool gltf_skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                     const unsigned char*, int, void*) {
  return true;
}

// The JSON text of a .gltf file, or the JSON chunk of a .glb file.
std::string gltf_json_text(const std::string& data, bool binary, const std::string& path) {
  if (!binary) return data;
  auto u32 = [&](size_t at) {
    uint32_t v = 0;
    std::memcpy(&v, data.data() + at, 4);
    return v;
  };
  if (data.size() < 20) throw FormatError(path + ": GLB: shorter than its 20-byte header");
  if (data.compare(0, 4, "glTF") != 0) throw FormatError(path + ": GLB: does not start with 'glTF'");
  if (u32(4) != 2) throw FormatError(path + ": GLB: version " + std::to_string(u32(4)) + ", expected 2");
  if (u32(8) > data.size())
    throw FormatError(path + ": GLB: header announces " + std::to_string(u32(8)) + " bytes, the file holds " +
                      std::to_string(data.size()));
  const uint64_t json_len = u32(12);
  if (20 + json_len > data.size()) throw FormatError(path + ": GLB: JSON chunk runs past the end of the file");
  if (u32(16) != 0x4E4F534Au) throw FormatError(path + ": GLB: first chunk is not JSON");
  return data.substr(20, json_len);
}

// True when `count` elements of `elem` bytes, `stride` apart, starting at
// `offset`, lie within `length` bytes (no overflow for any count).
bool fits(uint64_t offset, uint64_t stride, uint64_t count, uint64_t elem, uint64_t length) {
  if (count == 0) return offset <= length;
  if (offset > length || elem > length - offset) return false;
  const uint64_t room = length - offset - elem;  // bytes available after the first element
  return stride == 0 ? true : (count - 1) <= room / stride;
}

void check_node_transform(const tinygltf::Node& n, const std::string& where) {
  for (double x : n.matrix)
    if (!std::isfinite(x)) throw FormatError(where + ": matrix has a non-finite number");
  for (double x : n.translation)
    if (!std::isfinite(x)) throw FormatError(where + ": translation has a non-finite number");
  for (double x : n.scale)
    if (!std::isfinite(x) || x == 0) throw FormatError(where + ": scale must be finite and non-zero");
  for (double x : n.rotation)
    if (!std::isfinite(x)) throw FormatError(where + ": rotation has a non-finite number");
  if (!n.matrix.empty() && n.matrix.size() != 16)
    throw FormatError(where + ": matrix must hold 16 numbers, found " + std::to_string(n.matrix.size()));
  if (!n.translation.empty() && n.translation.size() != 3)
    throw FormatError(where + ": translation must hold 3 numbers");
  if (!n.scale.empty() && n.scale.size() != 3) throw FormatError(where + ": scale must hold 3 numbers");
  if (!n.rotation.empty()) {
    if (n.rotation.size() != 4) throw FormatError(where + ": rotation must be a quaternion of 4 numbers");
    const double len = Eigen::Vector4d(n.rotation[0], n.rotation[1], n.rotation[2], n.rotation[3]).stableNorm();
    if (!(std::abs(len - 1.0) <= kGltfRotationTolerance))
      throw FormatError(where + ": rotation quaternion has length " + detail::shown(len) + ", expected 1 within " +
                        detail::shown(kGltfRotationTolerance));
  }
  if (n.matrix.size() == 16) {
    // Column-major; glTF requires a matrix that decomposes into T * R * S.
    if (n.matrix[3] != 0 || n.matrix[7] != 0 || n.matrix[11] != 0 || n.matrix[15] != 1)
      throw FormatError(where + ": matrix must have [0, 0, 0, 1] as its last row");
    Eigen::Matrix3d L;
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) L(r, c) = n.matrix[c * 4 + r];
    for (int c = 0; c < 3; ++c)
      if (!(L.col(c).stableNorm() > 0)) throw FormatError(where + ": matrix scales an axis to zero");
    for (int c = 0; c < 3; ++c)
      for (int d = c + 1; d < 3; ++d) {
        const double cosine = L.col(c).normalized().dot(L.col(d).normalized());
        if (!(std::abs(cosine) <= kGltfRotationTolerance))
          throw FormatError(where + ": matrix shears (columns " + std::to_string(c) + " and " + std::to_string(d) +
                            " are not orthogonal: cosine " + detail::shown(cosine) + ", tolerance " +
                            detail::shown(kGltfRotationTolerance) + ")");
      }
  }
}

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
    T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) T.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return T.matrix();
}

void parse_gltf(const std::string& path, std::vector<Eigen::Vector3f>& vertices,
                std::vector<std::array<int, 3>>& faces) {
  const bool binary = extension(path) == "glb";
  const std::string data = read_file(path);
  if (data.size() >= (uint64_t(1) << 32)) throw FormatError(path + ": glTF: file is larger than 4 GiB");
  // tinygltf recurses once per JSON level (extras, extensions): bound it first.
  detail::check_json_nesting(gltf_json_text(data, binary, path), path);

  tinygltf::TinyGLTF loader;
  tinygltf::FsCallbacks fs{&gltf_file_exists, &gltf_expand_path, &gltf_read_file, &gltf_write_file, nullptr};
  loader.SetFsCallbacks(fs);
  loader.SetImageLoader(&gltf_skip_image, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = detail::dirname(path);
  bool ok = false;
  try {
    ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(data.data()),
                                              static_cast<unsigned int>(data.size()), base_dir)
                : loader.LoadASCIIFromString(&model, &err, &warn, data.data(),
                                             static_cast<unsigned int>(data.size()), base_dir);
  } catch (const std::exception& e) {  // e.g. nlohmann-json's, for a value of the wrong type
    throw FormatError(path + ": glTF: " + e.what());
  }
  if (!ok) throw FormatError(path + ": glTF: " + (err.empty() ? "cannot be read" : err));

  const auto in_range = [](int i, size_t n) { return i >= 0 && static_cast<size_t>(i) < n; };
  auto read_accessor = [&](int index, const std::string& what, const std::string& where) -> const tinygltf::Accessor& {
    if (!in_range(index, model.accessors.size()))
      throw FormatError(where + ": " + what + " accessor " + std::to_string(index) + " does not exist");
    return model.accessors[index];
  };
  // The bytes an accessor reads, checked against its view and buffer.
  struct View {
    const unsigned char* base;
    size_t stride;
  };
  auto accessor_bytes = [&](const tinygltf::Accessor& acc, size_t elem, const std::string& what,
                            const std::string& where) -> View {
    if (acc.sparse.isSparse) throw FormatError(where + ": " + what + ": sparse accessors are not supported");
    if (!in_range(acc.bufferView, model.bufferViews.size()))
      throw FormatError(where + ": " + what + ": bufferView " + std::to_string(acc.bufferView) + " does not exist");
    const auto& view = model.bufferViews[acc.bufferView];
    if (!in_range(view.buffer, model.buffers.size()))
      throw FormatError(where + ": " + what + ": buffer " + std::to_string(view.buffer) + " does not exist");
    const auto& buf = model.buffers[view.buffer];
    if (!fits(view.byteOffset, 1, view.byteLength, 1, buf.data.size()))
      throw FormatError(where + ": " + what + ": bufferView " + std::to_string(acc.bufferView) +
                        " runs past the end of its buffer");
    const size_t stride = view.byteStride ? view.byteStride : elem;
    if (stride < elem)
      throw FormatError(where + ": " + what + ": byteStride " + std::to_string(stride) + " is shorter than an element");
    if (!fits(acc.byteOffset, stride, acc.count, elem, view.byteLength))
      throw FormatError(where + ": " + what + ": " + std::to_string(acc.count) +
                        " elements run past the end of their bufferView");
    return {buf.data.data() + view.byteOffset + acc.byteOffset, stride};
  };

  // glTF nodes form disjoint trees: a node reached twice is a cycle or has
  // two parents. Walked with an explicit stack so that depth costs no stack.
  std::vector<char> seen(model.nodes.size(), 0);
  struct Item {
    int node;
    Eigen::Matrix4d parent;
  };
  auto walk = [&](int root) {
    std::vector<Item> stack{{root, Eigen::Matrix4d::Identity()}};
    while (!stack.empty()) {
      const Item item = stack.back();
      stack.pop_back();
      const int ni = item.node;
      const std::string where_node = path + ": glTF node " + std::to_string(ni);
      if (!in_range(ni, model.nodes.size())) throw FormatError(where_node + " does not exist");
      if (seen[ni]) throw FormatError(where_node + " is reached twice (a cycle, or a node with two parents)");
      seen[ni] = 1;
      const tinygltf::Node& node = model.nodes[ni];
      check_node_transform(node, where_node);
      const Eigen::Matrix4d M = item.parent * node_matrix(node);
      if (node.mesh >= 0) {
        if (!in_range(node.mesh, model.meshes.size()))
          throw FormatError(where_node + ": mesh " + std::to_string(node.mesh) + " does not exist");
        const tinygltf::Mesh& mesh = model.meshes[node.mesh];
        for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
          const auto& prim = mesh.primitives[pi];
          const std::string where = path + ": mesh " + std::to_string(node.mesh) + " primitive " + std::to_string(pi);
          if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;
          auto it = prim.attributes.find("POSITION");
          if (it == prim.attributes.end()) throw FormatError(where + ": no POSITION attribute");
          const auto& acc = read_accessor(it->second, "POSITION", where);
          if (acc.type != TINYGLTF_TYPE_VEC3 || acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
            throw FormatError(where + ": POSITION must be float VEC3");
          const View pv = accessor_bytes(acc, 12, "POSITION", where);
          if (vertices.size() + acc.count > kMaxGltfVertices)
            throw FormatError(where + ": the scene holds more than " + std::to_string(kMaxGltfVertices) + " vertices");
          const size_t first = vertices.size();
          for (size_t i = 0; i < acc.count; ++i) {
            float xyz[3];
            std::memcpy(xyz, pv.base + pv.stride * i, 12);
            Eigen::Vector4d p = M * Eigen::Vector4d(xyz[0], xyz[1], xyz[2], 1.0);
            Eigen::Vector3f q = p.head<3>().cast<float>();
            if (!q.allFinite()) check_finite(q, where + ": vertex " + std::to_string(i));
            vertices.push_back(q);
          }
          std::vector<int> idx;
          if (prim.indices >= 0) {
            const auto& ia = read_accessor(prim.indices, "index", where);
            size_t comp = 0;
            if (ia.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) comp = 1;
            else if (ia.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) comp = 2;
            else if (ia.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) comp = 4;
            else throw FormatError(where + ": indices must be unsigned byte, short or int");
            if (ia.type != TINYGLTF_TYPE_SCALAR) throw FormatError(where + ": indices must be SCALAR");
            const View iv = accessor_bytes(ia, comp, "indices", where);
            idx.reserve(ia.count);
            for (size_t i = 0; i < ia.count; ++i) {
              const unsigned char* p = iv.base + iv.stride * i;
              uint32_t k = 0;
              if (comp == 1) k = *p;
              else if (comp == 2) { uint16_t s; std::memcpy(&s, p, 2); k = s; }
              else { std::memcpy(&k, p, 4); }
              if (k >= acc.count) throw FormatError(where + ": index " + std::to_string(k) + " names no vertex");
              idx.push_back(static_cast<int>(first + k));
            }
          } else {
            for (size_t i = 0; i < acc.count; ++i) idx.push_back(static_cast<int>(first + i));
          }
          if (faces.size() + idx.size() / 3 > kMaxGltfVertices)
            throw FormatError(where + ": the scene holds more than " + std::to_string(kMaxGltfVertices) + " triangles");
          for (size_t i = 0; i + 2 < idx.size(); i += 3) faces.push_back({idx[i], idx[i + 1], idx[i + 2]});
        }
      }
      for (int c : node.children) stack.push_back({c, M});
    }
  };
  if (!model.scenes.empty()) {
    const int s = model.defaultScene >= 0 ? model.defaultScene : 0;
    if (!in_range(s, model.scenes.size()))
      throw FormatError(path + ": glTF scene " + std::to_string(model.defaultScene) + " does not exist (the file has " +
                        std::to_string(model.scenes.size()) + ")");
    for (int r : model.scenes[s].nodes) walk(r);
  } else {
    if (model.defaultScene >= 0)
      throw FormatError(path + ": glTF scene " + std::to_string(model.defaultScene) + " does not exist (the file has none)");
    // No scene: every node without a parent is a root.
    std::vector<char> child(model.nodes.size(), 0);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (in_range(c, model.nodes.size())) child[c] = 1;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!child[i]) walk(static_cast<int>(i));
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!seen[i]) throw FormatError(path + ": glTF node " + std::to_string(i) + " lies on a cycle of children");
  }
}

// --- welding -----------------------------------------------------------------

// An open-addressing hash table from keys to non-negative ints, sized once
// for `capacity` keys: no allocation per entry, as unordered_map would make
// for each of millions of cells and edges.
template <class Key, class Hash>
class FlatIndex {
 public:
  explicit FlatIndex(size_t capacity) {
    size_t n = 16;
    while (n < 2 * capacity) n <<= 1;
    keys_.resize(n);
    values_.assign(n, -1);
    mask_ = n - 1;
  }
  // The value slot of `key`, or nullptr when absent.
  int* find(const Key& key) {
    for (size_t i = Hash{}(key) & mask_;; i = (i + 1) & mask_) {
      if (values_[i] < 0) return nullptr;
      if (keys_[i] == key) return &values_[i];
    }
  }
  // The value slot of `key`, set to `value` when the key is new; true when new.
  std::pair<int*, bool> emplace(const Key& key, int value) {
    for (size_t i = Hash{}(key) & mask_;; i = (i + 1) & mask_) {
      if (values_[i] < 0) {
        keys_[i] = key;
        values_[i] = value;
        return {&values_[i], true};
      }
      if (keys_[i] == key) return {&values_[i], false};
    }
  }

 private:
  std::vector<Key> keys_;
  std::vector<int> values_;
  size_t mask_ = 0;
};

uint64_t mix(uint64_t x) {  // splitmix64's finaliser: spreads nearby keys over the table
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

struct CellHash {
  size_t operator()(const std::array<int64_t, 3>& c) const {
    return mix(static_cast<uint64_t>(c[0]) * 73856093ULL ^ static_cast<uint64_t>(c[1]) * 19349663ULL ^
               static_cast<uint64_t>(c[2]) * 83492791ULL);
  }
};
struct EdgeHash {
  size_t operator()(uint64_t k) const { return mix(k); }
};

// Merges vertices closer than `tol`; returns the new index of each input vertex.
// A hash grid of cells 8 tol wide, each cell a linked list of its kept
// vertices: a point looks in its own cell and, along each axis where it lies
// within tol of a face, the cell across it (two cells on average). Linear.
std::vector<int> weld(const std::vector<Eigen::Vector3f>& in, float tol,
                      std::vector<Eigen::Vector3f>& out) {
  FlatIndex<std::array<int64_t, 3>, CellHash> head(in.size());
  std::vector<int> next;  // next kept vertex in the same cell, -1 at the end
  std::vector<int> remap(in.size());
  const double t = tol > 0 ? tol : 1e-12, cell = 8.0 * t;
  for (size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3f& p = in[i];
    std::array<int64_t, 3> c, side;
    for (int k = 0; k < 3; ++k) {
      // Clamped so that a tiny cell and a huge coordinate cannot overflow.
      const double q = std::clamp(static_cast<double>(p[k]) / cell, -4e18, 4e18), f = std::floor(q);
      c[k] = static_cast<int64_t>(f);
      const double frac = q - f;
      side[k] = frac * cell <= t ? -1 : (1 - frac) * cell <= t ? 1 : 0;  // 0: no neighbour within tol
    }
    int found = -1;
    for (int m = 0; m < 8 && found < 0; ++m) {
      if (((m & 1) && !side[0]) || ((m & 2) && !side[1]) || ((m & 4) && !side[2])) continue;
      const int* h = head.find({c[0] + (m & 1 ? side[0] : 0), c[1] + (m & 2 ? side[1] : 0), c[2] + (m & 4 ? side[2] : 0)});
      if (!h) continue;
      for (int j = *h; j >= 0; j = next[j])
        if ((out[j] - p).norm() <= tol) { found = j; break; }
    }
    if (found < 0) {
      found = static_cast<int>(out.size());
      out.push_back(p);
      auto [h, inserted] = head.emplace(c, found);
      next.push_back(inserted ? -1 : *h);
      *h = found;
    }
    remap[i] = found;
  }
  return remap;
}

// The largest distance between two points, from below: the extreme points
// along 64 directions spread over a hemisphere (every direction lies within
// 14.4 degrees of one of them), then alternating farthest-point searches from
// the best pair until it stops growing. The result is at least cos(14.4 deg)
// = 0.968 of the diameter, usually exactly it, at O(n) per direction instead
// of the O(n^2) of all pairs.
double approximate_diameter(const std::vector<Eigen::Vector3f>& pts) {
  if (pts.size() < 2) return 0;
  constexpr int kDirections = 64;
  const auto farthest_from = [&](const Eigen::Vector3f& a) {
    size_t best = 0;
    double d2 = -1;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double d = (pts[i] - a).cast<double>().squaredNorm();
      if (d > d2) d2 = d, best = i;
    }
    return best;
  };
  double best2 = 0;
  size_t best_a = 0, best_b = 0;
  for (int k = 0; k < kDirections; ++k) {
    // A Fibonacci spiral over the upper hemisphere.
    const double z = 1.0 - (k + 0.5) / kDirections;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z)), phi = k * 2.399963229728653;
    const Eigen::Vector3d u(r * std::cos(phi), r * std::sin(phi), z);
    size_t lo = 0, hi = 0;
    double vlo = INFINITY, vhi = -INFINITY;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double v = pts[i].cast<double>().dot(u);
      if (v < vlo) vlo = v, lo = i;
      if (v > vhi) vhi = v, hi = i;
    }
    const double d2 = (pts[hi] - pts[lo]).cast<double>().squaredNorm();
    if (d2 > best2) best2 = d2, best_a = lo, best_b = hi;
  }
  for (int round = 0; round < 8; ++round) {
    const size_t c = farthest_from(pts[best_a]);
    const double d2 = (pts[c] - pts[best_a]).cast<double>().squaredNorm();
    if (!(d2 > best2)) break;
    best2 = d2;
    best_b = best_a;
    best_a = c;
  }
  (void)best_b;
  return std::sqrt(best2);
}

// meshoptimizer's simplifier on welded triangles: at most `budget` faces
// where the error allows, never an error above `max_error_m`. Returns the
// error reached (metres); `faces` is replaced.
double simplify(const std::vector<Eigen::Vector3f>& vertices, std::vector<std::array<int, 3>>& faces,
                size_t budget, double max_error_m) {
  std::vector<unsigned int> in(3 * faces.size()), out(3 * faces.size());
  for (size_t i = 0; i < faces.size(); ++i)
    for (int k = 0; k < 3; ++k) in[3 * i + k] = static_cast<unsigned int>(faces[i][k]);
  const float* xyz = vertices.data()->data();
  const float scale = meshopt_simplifyScale(xyz, vertices.size(), sizeof(Eigen::Vector3f));
  if (!(scale > 0)) return 0.0;
  float error = 0;
  const size_t n = meshopt_simplify(out.data(), in.data(), in.size(), xyz, vertices.size(), sizeof(Eigen::Vector3f),
                                    3 * budget, static_cast<float>(max_error_m / scale), 0, &error);
  faces.resize(n / 3);
  for (size_t i = 0; i < faces.size(); ++i)
    faces[i] = {static_cast<int>(out[3 * i]), static_cast<int>(out[3 * i + 1]), static_cast<int>(out[3 * i + 2])};
  return static_cast<double>(error) * scale;
}

}  // namespace

std::string MeshLoadOptions::validate() const {
  if (!(scale > 0) || !std::isfinite(scale)) return "scale must be a positive number";
  if (!(weld_tolerance >= 0) || !(weld_tolerance < 1)) return "weld_tolerance must lie in [0, 1)";
  if (!(max_simplification_error_m >= 0) || !std::isfinite(max_simplification_error_m))
    return "max_simplification_error_m must be a finite number >= 0";
  return "";
}

Mesh Mesh::load(const std::string& path, const MeshLoadOptions& options) {
  std::error_code ec;  // a folder opens as an empty file on Linux: say what it is
  if (std::filesystem::is_directory(path, ec)) throw FileError(path + ": is a directory, not a mesh file");
  const std::string ext = extension(path);
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> faces;
  if (ext == "gltf" || ext == "glb") {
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
  const std::string bad = options.validate();
  if (!bad.empty()) throw FormatError(where + ": " + bad);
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
  m.source_triangles_ = welded.size();
  if (options.face_budget > 0 && welded.size() > options.face_budget) {
    m.simplification_error_m_ = simplify(m.vertices_, welded, options.face_budget,
                                         options.max_simplification_error_m);
    m.simplified_ = true;
  }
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
  diameter_ = approximate_diameter(pts);

  // Each edge's first two faces and its face count (a third face only makes
  // it non-manifold).
  FlatIndex<uint64_t, EdgeHash> edge_index(3 * triangles_.size());
  std::vector<std::array<int, 3>> edge_faces;  // f0, f1, count
  for (size_t t = 0; t < triangles_.size(); ++t) {
    const auto& v = triangles_[t].v;
    for (int k = 0; k < 3; ++k) {
      int a = v[k], b = v[(k + 1) % 3];
      uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | static_cast<uint32_t>(std::max(a, b));
      auto [slot, inserted] = edge_index.emplace(key, static_cast<int>(segments_.size()));
      if (inserted) {
        Segment s;
        s.v0 = a;
        s.v1 = b;
        s.midpoint = 0.5f * (vertices_[a] + vertices_[b]);
        segments_.push_back(s);
        edge_faces.push_back({-1, -1, 0});
      }
      auto& ef = edge_faces[*slot];
      if (ef[2] < 2) ef[ef[2]] = static_cast<int>(t);
      ++ef[2];
    }
  }
  for (size_t e = 0; e < segments_.size(); ++e) {
    Segment& s = segments_[e];
    const auto& fs = edge_faces[e];
    s.face_count = fs[2];
    s.f0 = fs[0];
    s.n0 = triangles_[fs[0]].normal;
    if (fs[2] >= 2) {
      s.f1 = fs[1];
      s.n1 = triangles_[fs[1]].normal;
      s.dihedral_deg = static_cast<float>(
          std::acos(std::clamp(double(s.n0.dot(s.n1)), -1.0, 1.0)) * 180.0 / M_PI);
    } else {
      s.n1 = s.n0;
    }
    if (fs[2] >= 3) non_manifold_.push_back(static_cast<int>(e));
  }
  order_segments_into_chains();
}

void Mesh::order_segments_into_chains() {
  const int n = static_cast<int>(segments_.size());
  const auto crease_class = [&](const Segment& s) { return s.face_count != 2 ? 2 : (s.dihedral_deg > 20.f ? 1 : 0); };
  // Segments at each vertex, one list per class, in segment order: list
  // (cls, v) is items[cls][first[cls][v] .. first[cls][v] + size[cls][v]).
  const int nv = static_cast<int>(vertices_.size());
  std::vector<int> first[3], size[3], items[3];
  for (int cls = 0; cls < 3; ++cls) first[cls].assign(nv + 1, 0), size[cls].assign(nv, 0);
  for (int e = 0; e < n; ++e) {
    const int cls = crease_class(segments_[e]);
    ++first[cls][segments_[e].v0 + 1];
    ++first[cls][segments_[e].v1 + 1];
  }
  for (int cls = 0; cls < 3; ++cls) {
    for (int v = 0; v < nv; ++v) first[cls][v + 1] += first[cls][v];
    items[cls].resize(first[cls][nv]);
  }
  for (int e = 0; e < n; ++e) {
    const int cls = crease_class(segments_[e]);
    for (int v : {segments_[e].v0, segments_[e].v1}) items[cls][first[cls][v] + size[cls][v]++] = e;
  }
  std::vector<char> done(n, 0);
  std::vector<Segment> ordered;
  ordered.reserve(n);
  // Walks from vertex `v` along the straightest unused segment of the same
  // class. At a vertex with many segments (a fan's apex) used ones are
  // dropped from its list and only the first kScan unused ones are weighed,
  // so that a walk through it costs O(kScan), not O(degree).
  constexpr int kScan = 256;
  const auto next_from = [&](int v, const Eigen::Vector3f& dir, int cls) {
    int* list = items[cls].data() + first[cls][v];
    int& count = size[cls][v];
    const bool large = count > kScan;
    int best = -1;
    float best_dot = -2.f;
    int weighed = 0;
    for (int i = 0; i < count && weighed < kScan;) {
      const int e = list[i];
      if (done[e]) {
        if (large) list[i] = list[--count];
        else ++i;
        continue;
      }
      const Segment& s = segments_[e];
      int other = s.v0 == v ? s.v1 : s.v0;
      float d = (vertices_[other] - vertices_[v]).normalized().dot(dir);
      if (d > best_dot) best_dot = d, best = e;
      if (large) ++weighed;
      ++i;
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
