// A link's CAD model and the two tables of the method (step 3): the triangle
// index table (each triangle's normal and three vertices) and the segment
// index table (each edge's endpoints, midpoint, the normals of its one or two
// faces and its dihedral angle). Loads STL (binary or ASCII, told apart by
// content), glTF 2.0 / GLB and OBJ, and welds duplicate vertices first so that
// edges are shared between triangles by vertex identity.
//
// The segment table is ordered into chains: consecutive segments share a
// vertex wherever the mesh allows, so that "consecutive short edges joined in
// order" (claim 6 sampling) walks along the mesh's edge polylines.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

namespace linktrack {

struct Triangle {
  Eigen::Vector3f normal;  // unit, outward by the right-hand rule
  std::array<int, 3> v;    // vertex indices
};

struct Segment {
  int v0 = -1, v1 = -1;       // endpoints (vertex indices)
  Eigen::Vector3f midpoint = Eigen::Vector3f::Zero();
  int f0 = -1, f1 = -1;       // adjacent faces; f1 = -1 for a border edge
  Eigen::Vector3f n0 = Eigen::Vector3f::Zero(), n1 = Eigen::Vector3f::Zero();  // their normals (n1 = n0 for a border edge)
  float dihedral_deg = 0.f;   // angle between n0 and n1; 0 = flat
  int face_count = 0;         // 1 border, 2 manifold, 3+ non-manifold
};

struct MeshLoadOptions {
  double scale = 1.0;           // applied to coordinates after loading
  double weld_tolerance = 1e-6; // relative to the bounding-box diagonal
  // Meshes with more triangles than this are simplified once at load
  // (meshoptimizer), towards this many triangles; 0 never simplifies. CAD
  // exports of 10^5-10^6 triangles per link cost render and edge time without
  // changing the contour; the link models of the samples stay below it.
  size_t face_budget = 200000;
  // The simplification stops before any vertex moves further than this from
  // the original surface (metres): 0.1 mm, a tenth of a pixel for a 600 px
  // focal length at 0.6 m, so the contour moves well under a pixel.
  double max_simplification_error_m = 1e-4;

  // Empty when valid, else what is wrong.
  std::string validate() const;
};

class Mesh {
 public:
  Mesh() = default;

  // Loads a mesh file; the format is told by content (STL binary vs ASCII)
  // and by extension for .gltf/.glb/.obj. FileError / FormatError on bad input.
  static Mesh load(const std::string& path, const MeshLoadOptions& options = {});
  // Builds the tables from raw triangles (3 vertices each); `where` names
  // the source in errors.
  static Mesh from_triangles(const std::vector<Eigen::Vector3f>& corners,
                             const std::string& where, const MeshLoadOptions& options = {});
  static Mesh from_indexed(const std::vector<Eigen::Vector3f>& vertices,
                           const std::vector<std::array<int, 3>>& faces,
                           const std::string& where, const MeshLoadOptions& options = {});

  const std::vector<Eigen::Vector3f>& vertices() const { return vertices_; }
  const std::vector<Triangle>& triangles() const { return triangles_; }
  const std::vector<Segment>& segments() const { return segments_; }

  // Edges shared by three or more faces (indices into segments()).
  const std::vector<int>& non_manifold_segments() const { return non_manifold_; }
  // Triangles dropped because they had no area after welding.
  int degenerate_triangles() const { return degenerate_; }

  Eigen::Vector3f bbox_min() const { return bbox_min_; }
  Eigen::Vector3f bbox_max() const { return bbox_max_; }
  // Centre of the bounding box: the pivot of the viewpoint grid by default.
  Eigen::Vector3f centre() const { return 0.5f * (bbox_min_ + bbox_max_); }
  // Largest distance between two vertices (metres), from below: at least
  // 0.968 of it and usually exact (see approximate_diameter in mesh.cpp).
  double diameter() const { return diameter_; }
  const std::string& source() const { return source_; }

  // Simplification at load (MeshLoadOptions::face_budget): the triangle count
  // of the file (after welding), and the largest distance the simplification
  // moved the surface (metres; 0 when the mesh was not simplified).
  size_t source_triangles() const { return source_triangles_; }
  bool simplified() const { return simplified_; }
  double simplification_error_m() const { return simplification_error_m_; }

  // Writes the triangle table as a binary STL file.
  void write_stl(const std::string& path) const;

 private:
  void build_tables(const std::vector<std::array<int, 3>>& faces);
  void order_segments_into_chains();

  std::string source_;
  std::vector<Eigen::Vector3f> vertices_;
  std::vector<Triangle> triangles_;
  std::vector<Segment> segments_;
  std::vector<int> non_manifold_;
  int degenerate_ = 0;
  Eigen::Vector3f bbox_min_ = Eigen::Vector3f::Zero(), bbox_max_ = Eigen::Vector3f::Zero();
  double diameter_ = 0.0;
  size_t source_triangles_ = 0;
  bool simplified_ = false;
  double simplification_error_m_ = 0.0;
};

}  // namespace linktrack
