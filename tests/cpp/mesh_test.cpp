// Mesh loading, welding, the triangle and segment tables, and every bad mesh
// input the foundation promises a clear error for.
#include "linktrack/mesh.h"

#include <cmath>
#include <cstring>
#include <set>

#include "linktrack/error.h"
#include "test_util.h"

namespace linktrack {
namespace {

using test::TempDir;

TEST(Mesh, CubeTablesAfterWelding) {
  Mesh m = Mesh::from_triangles(test::cube_corners(), "cube");
  EXPECT_EQ(m.vertices().size(), 8u);  // 36 corners welded into 8
  EXPECT_EQ(m.triangles().size(), 12u);
  ASSERT_EQ(m.segments().size(), 18u);
  int creases = 0, flat = 0;
  for (const Segment& s : m.segments()) {
    EXPECT_EQ(s.face_count, 2);
    if (std::abs(s.dihedral_deg - 90.f) < 1e-3f) ++creases;
    if (std::abs(s.dihedral_deg) < 1e-3f) ++flat;
    EXPECT_TRUE(s.midpoint.isApprox(0.5f * (m.vertices()[s.v0] + m.vertices()[s.v1])));
  }
  EXPECT_EQ(creases, 12);
  EXPECT_EQ(flat, 6);
  EXPECT_TRUE(m.non_manifold_segments().empty());
  EXPECT_NEAR(m.diameter(), std::sqrt(3.0), 1e-6);
  EXPECT_TRUE(m.centre().isApprox(Eigen::Vector3f(0.5f, 0.5f, 0.5f)));
  // Normals point outwards: away from the centre.
  for (const Triangle& t : m.triangles()) {
    Eigen::Vector3f c = (m.vertices()[t.v[0]] + m.vertices()[t.v[1]] + m.vertices()[t.v[2]]) / 3.f;
    EXPECT_GT(t.normal.dot(c - m.centre()), 0.f);
  }
}

TEST(Mesh, SegmentsAreOrderedIntoChains) {
  Mesh m = Mesh::from_triangles(test::cube_corners(), "cube");
  // The 12 crease edges of a cube form chains; most consecutive pairs of the
  // same kind share a vertex (each chain's end is a break).
  int joined = 0;
  const auto& s = m.segments();
  for (size_t i = 1; i < s.size(); ++i)
    if (s[i].v0 == s[i - 1].v1) ++joined;
  EXPECT_GE(joined, 10);
}

TEST(Mesh, BinaryAndAsciiStlAgree) {
  TempDir t;
  auto c = test::cube_corners(0.1f);
  test::write_bytes(t.path("b.stl"), test::binary_stl(c));
  test::write_text(t.path("a.stl"), test::ascii_stl(c));
  // Content decides, not the extension: an ASCII file called .STL.
  test::write_text(t.path("ascii_named_upper.STL"), test::ascii_stl(c));
  Mesh b = Mesh::load(t.path("b.stl")), a = Mesh::load(t.path("a.stl")),
       u = Mesh::load(t.path("ascii_named_upper.STL"));
  EXPECT_EQ(a.triangles().size(), 12u);
  EXPECT_EQ(b.triangles().size(), 12u);
  EXPECT_EQ(u.vertices().size(), 8u);
  EXPECT_NEAR(a.diameter(), b.diameter(), 1e-6);
}

TEST(Mesh, BinaryStlStartingWithSolidIsBinary) {
  TempDir t;
  std::string data = test::binary_stl(test::cube_corners());
  std::memcpy(data.data(), "solid but binary", 16);
  test::write_bytes(t.path("x.stl"), data);
  EXPECT_EQ(Mesh::load(t.path("x.stl")).triangles().size(), 12u);
}

TEST(Mesh, ScaleAndRoundTripThroughWriteStl) {
  TempDir t;
  MeshLoadOptions o;
  o.scale = 0.001;
  Mesh m = Mesh::from_triangles(test::cube_corners(100.f), "mm cube", o);
  EXPECT_NEAR(m.diameter(), 0.1 * std::sqrt(3.0), 1e-6);
  m.write_stl(t.path("w.stl"));
  Mesh r = Mesh::load(t.path("w.stl"));
  EXPECT_EQ(r.triangles().size(), 12u);
  EXPECT_NEAR(r.diameter(), m.diameter(), 1e-6);
}

TEST(Mesh, ObjWithPolygonsAndNegativeIndices) {
  TempDir t;
  test::write_text(t.path("q.obj"),
                   "# a square as one quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n");
  Mesh m = Mesh::load(t.path("q.obj"));
  EXPECT_EQ(m.triangles().size(), 2u);
  int border = 0;
  for (const Segment& s : m.segments()) border += s.face_count == 1;
  EXPECT_EQ(border, 4);
}

TEST(Mesh, GltfWithEmbeddedBuffer) {
  TempDir t;
  // One triangle: 3 float positions, base64 embedded.
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const unsigned char* p = reinterpret_cast<const unsigned char*>(pos);
  static const char* tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string b64;
  for (int i = 0; i < 36; i += 3) {
    uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    for (int k = 3; k >= 0; --k) b64 += tbl[(v >> (6 * k)) & 63];
  }
  test::write_text(t.path("tri.gltf"),
                   R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
  "nodes":[{"mesh":0,"translation":[0,0,2]}],
  "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
  "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
  "bufferViews":[{"buffer":0,"byteLength":36}],
  "buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" + b64 + R"("}]})");
  Mesh m = Mesh::load(t.path("tri.gltf"));
  ASSERT_EQ(m.triangles().size(), 1u);
  EXPECT_FLOAT_EQ(m.vertices()[0].z(), 2.f);  // node translation applied
}

TEST(Mesh, NonManifoldEdgeIsKeptAndReported) {
  // Three triangles sharing the edge (0,0,0)-(1,0,0).
  std::vector<Eigen::Vector3f> c = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0},  {1, 0, 0}, {0, 0, 0},
                                    {0, -1, 0}, {0, 0, 0}, {1, 0, 0}, {0, 0, 1}};
  Mesh m = Mesh::from_triangles(c, "fan");
  ASSERT_EQ(m.non_manifold_segments().size(), 1u);
  EXPECT_EQ(m.segments()[m.non_manifold_segments()[0]].face_count, 3);
}

// --- bad input ---------------------------------------------------------------

TEST(MeshBadInput, TruncatedBinaryStl) {
  TempDir t;
  std::string d = test::binary_stl(test::cube_corners());
  test::write_bytes(t.path("t.stl"), d.substr(0, d.size() - 17));
  EXPECT_THROW_MSG(Mesh::load(t.path("t.stl")), FormatError, "truncated binary STL");
  EXPECT_THROW_MSG(Mesh::load(t.path("t.stl")), FormatError, "t.stl");
  test::write_bytes(t.path("h.stl"), d.substr(0, 40));
  EXPECT_THROW_MSG(Mesh::load(t.path("h.stl")), FormatError, "84-byte header");
}

TEST(MeshBadInput, HeaderAnnouncesMoreTriangles) {
  TempDir t;
  std::string d = test::binary_stl(test::cube_corners());
  uint32_t n = 20;
  std::memcpy(d.data() + 80, &n, 4);
  test::write_bytes(t.path("more.stl"), d);
  EXPECT_THROW_MSG(Mesh::load(t.path("more.stl")), FormatError,
                   "header announces 20 triangles but the file holds 12");
}

TEST(MeshBadInput, AsciiMissingEndloop) {
  TempDir t;
  std::string a = test::ascii_stl(test::cube_corners());
  auto p = a.find("  endloop\n");
  a.erase(p, 10);
  test::write_text(t.path("e.stl"), a);
  EXPECT_THROW_MSG(Mesh::load(t.path("e.stl")), FormatError, "line 7: missing 'endloop'");
}

TEST(MeshBadInput, NanAndInfCoordinates) {
  TempDir t;
  auto c = test::cube_corners();
  c[4].y() = NAN;
  test::write_bytes(t.path("nan.stl"), test::binary_stl(c));
  EXPECT_THROW_MSG(Mesh::load(t.path("nan.stl")), FormatError, "triangle 1: vertex coordinate is NaN or Inf");
  std::string a = test::ascii_stl(test::cube_corners());
  a.replace(a.find("vertex 0 0 0"), 12, "vertex 0 inf 0");
  test::write_text(t.path("inf.stl"), a);
  EXPECT_THROW_MSG(Mesh::load(t.path("inf.stl")), FormatError, "line 4");
}

TEST(MeshBadInput, EmptyMesh) {
  TempDir t;
  test::write_bytes(t.path("empty.stl"), test::binary_stl({}));
  EXPECT_THROW_MSG(Mesh::load(t.path("empty.stl")), FormatError, "mesh is empty");
  test::write_text(t.path("empty_ascii.stl"), "solid x\nendsolid x\n");
  EXPECT_THROW_MSG(Mesh::load(t.path("empty_ascii.stl")), FormatError, "mesh is empty");
  // All triangles degenerate is empty too.
  std::vector<Eigen::Vector3f> flat = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  EXPECT_THROW_MSG(Mesh::from_triangles(flat, "line"), FormatError, "zero area");
}

TEST(MeshBadInput, MissingOrUnreadablePath) {
  EXPECT_THROW_MSG(Mesh::load("/nonexistent/link.stl"), FileError, "/nonexistent/link.stl: cannot open");
  TempDir t;
  std::filesystem::create_directories(t.path("a_folder.stl"));
  EXPECT_THROW(Mesh::load(t.path("a_folder.stl")), Error);
}

// A disc of n triangles around one apex: a vertex of degree n.
std::vector<Eigen::Vector3f> fan_corners(int n) {
  std::vector<Eigen::Vector3f> c;
  for (int i = 0; i < n; ++i) {
    const float a0 = 2.f * float(M_PI) * i / n, a1 = 2.f * float(M_PI) * (i + 1) / n;
    c.push_back(Eigen::Vector3f::Zero());
    c.emplace_back(std::cos(a0), std::sin(a0), 0.f);
    c.emplace_back(std::cos(a1), std::sin(a1), 0.f);
  }
  return c;
}

TEST(Mesh, FanOfHighDegreeKeepsEverySegmentOnce) {
  // The apex has degree 5000, past the chain walk's scan limit.
  Mesh m = Mesh::from_triangles(fan_corners(5000), "fan");
  ASSERT_EQ(m.segments().size(), 10000u);
  std::set<std::pair<int, int>> seen;
  int border = 0;
  for (const Segment& s : m.segments()) {
    EXPECT_TRUE(seen.insert({std::min(s.v0, s.v1), std::max(s.v0, s.v1)}).second);
    border += s.face_count == 1;
  }
  EXPECT_EQ(border, 5000);
  // The rim comes first (border class) as one closed chain.
  for (int i = 1; i < 5000; ++i) EXPECT_EQ(m.segments()[i].v0, m.segments()[i - 1].v1) << i;
  EXPECT_NEAR(m.diameter(), 2.0, 1e-6);
}

TEST(Mesh, SimplificationAboveTheFaceBudget) {
  // A finely tessellated flat square: simplifies to a few triangles with no error.
  std::vector<Eigen::Vector3f> v;
  std::vector<std::array<int, 3>> f;
  const int n = 60;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) v.emplace_back(float(x) / n, float(y) / n, 0.f);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const int a = y * (n + 1) + x;
      f.push_back({a, a + 1, a + n + 2});
      f.push_back({a, a + n + 2, a + n + 1});
    }
  MeshLoadOptions o;
  Mesh full = Mesh::from_indexed(v, f, "grid", o);
  EXPECT_FALSE(full.simplified());
  EXPECT_EQ(full.triangles().size(), f.size());
  o.face_budget = 100;
  Mesh small = Mesh::from_indexed(v, f, "grid", o);
  EXPECT_TRUE(small.simplified());
  EXPECT_EQ(small.source_triangles(), f.size());
  EXPECT_LE(small.triangles().size(), 100u);
  EXPECT_LE(small.simplification_error_m(), o.max_simplification_error_m);
  // The outline (border edges) keeps the square's four corners.
  EXPECT_TRUE(small.bbox_min().isApprox(Eigen::Vector3f(0, 0, 0)));
  EXPECT_TRUE(small.bbox_max().isApprox(Eigen::Vector3f(1, 1, 0)));
  o.max_simplification_error_m = -1;
  EXPECT_THROW_MSG(Mesh::from_indexed(v, f, "grid", o), FormatError, "grid: max_simplification_error_m");
}

TEST(MeshBadInput, GltfNodeGraphs) {
  TempDir t;
  const std::string head = R"({"asset":{"version":"2.0"},"meshes":[],"nodes":)";
  test::write_text(t.path("self.gltf"), head + R"([{"children":[0]}],"scenes":[{"nodes":[0]}]})");
  EXPECT_THROW_MSG(Mesh::load(t.path("self.gltf")), FormatError, "self.gltf: glTF node 0 is reached twice");
  test::write_text(t.path("loop.gltf"), head + R"([{"children":[1]},{"children":[0]}]})");
  EXPECT_THROW_MSG(Mesh::load(t.path("loop.gltf")), FormatError, "loop.gltf: glTF node 0 lies on a cycle");
  test::write_text(t.path("scene.gltf"), head + R"([{}],"scenes":[{"nodes":[0]}],"scene":2147483647})");
  EXPECT_THROW_MSG(Mesh::load(t.path("scene.gltf")), FormatError, "scene.gltf: glTF scene 2147483647 does not exist");
  test::write_text(t.path("deep.gltf"), head + R"([{}],"extras":)" + std::string(100000, '[') +
                                            std::string(100000, ']') + "}");
  EXPECT_THROW_MSG(Mesh::load(t.path("deep.gltf")), FormatError, "deep.gltf: line 1: JSON nested deeper than 64");
}

TEST(MeshBadInput, ObjNumbersAreStrict) {
  TempDir t;
  const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  test::write_text(t.path("a.obj"), head + "f 1.9 2.5 3.99\n");
  EXPECT_THROW_MSG(Mesh::load(t.path("a.obj")), FormatError, "a.obj: line 4: face index '1.9' is not an OBJ index");
  test::write_text(t.path("b.obj"), head + "f 1abc 2xyz 3\n");
  EXPECT_THROW_MSG(Mesh::load(t.path("b.obj")), FormatError, "b.obj: line 4: face index '1abc'");
  test::write_text(t.path("c.obj"), "v 0 0 0abc\n");
  EXPECT_THROW_MSG(Mesh::load(t.path("c.obj")), FormatError, "c.obj: line 1: vertex coordinate '0abc'");
  test::write_text(t.path("d.obj"), head + "f 1/1/1 2//2 -1\n");
  EXPECT_EQ(Mesh::load(t.path("d.obj")).triangles().size(), 1u);
}

}  // namespace
}  // namespace linktrack
