#include "linktrack/contours.h"

#include <cmath>

namespace linktrack {

ContourTable pack_contour_table(const Mesh& mesh, double crease_deg) {
  const auto& segs = mesh.segments();
  const auto& tris = mesh.triangles();
  const auto& V = mesh.vertices();
  ContourTable table;
  table.vertices = V;
  table.face_planes.resize(tris.size());
  for (size_t f = 0; f < tris.size(); ++f) {
    const Eigen::Vector3f& n = tris[f].normal;
    table.face_planes[f] = {n.x(), n.y(), n.z(), n.dot(V[tris[f].v[0]])};  // through a vertex of the face
  }
  // Edges between coplanar faces (the diagonals of flat quads: a third of a
  // typical CAD mesh) are never contours: both faces are always on the same
  // side of the camera. They are left out of the table, so neither path
  // classifies them.
  // Creases (and border and non-manifold edges) first, then the smooth
  // edges, each in the mesh's chain order: the device tells the two kinds by
  // index and loads no flag.
  std::vector<const Segment*> kept;
  const auto is_crease = [&](const Segment& s) { return s.face_count != 2 || s.dihedral_deg > crease_deg; };
  for (const Segment& s : segs)
    if (is_crease(s)) kept.push_back(&s);
  table.crease_count = static_cast<uint32_t>(kept.size());
  for (const Segment& s : segs)
    if (!is_crease(s) && s.dihedral_deg >= kFlatDeg) kept.push_back(&s);
  table.segments.resize(kept.size());
  table.segment_faces.resize(kept.size());
  for (size_t i = 0; i < kept.size(); ++i) {
    const Segment& s = *kept[i];
    PackedSegment& p = table.segments[i];
    for (int k = 0; k < 3; ++k) {
      p.p0[k] = V[s.v0][k];
      p.p1[k] = V[s.v1][k];
    }
    const uint32_t f0 = static_cast<uint32_t>(s.f0), f1 = static_cast<uint32_t>(s.f1 >= 0 ? s.f1 : s.f0);
    table.segment_faces[i] = {f0, f1};
    for (int k = 0; k < 3; ++k) {
      p.n0[k] = table.face_planes[f0][k];
      p.n1[k] = table.face_planes[f1][k];
    }
    p.d0 = table.face_planes[f0][3];
    p.d1 = table.face_planes[f1][3];
    p.v0 = static_cast<uint32_t>(s.v0);
    p.v1 = static_cast<uint32_t>(s.v1);
    if (is_crease(s)) p.v1 |= kSegmentCrease;
  }
  // Segments at each vertex, ascending (counting sort into CSR).
  table.vertex_offsets.assign(V.size() + 1, 0u);
  for (const Segment* s : kept) ++table.vertex_offsets[s->v0 + 1], ++table.vertex_offsets[s->v1 + 1];
  for (size_t v = 0; v < V.size(); ++v) table.vertex_offsets[v + 1] += table.vertex_offsets[v];
  table.vertex_segments.resize(2 * kept.size());
  std::vector<uint32_t> fill(table.vertex_offsets.begin(), table.vertex_offsets.end() - 1);
  for (size_t i = 0; i < kept.size(); ++i) {
    table.vertex_segments[fill[kept[i]->v0]++] = static_cast<uint32_t>(i);
    table.vertex_segments[fill[kept[i]->v1]++] = static_cast<uint32_t>(i);
  }
  return table;
}

PinholeF pinhole_of(const Camera& c) {
  return {static_cast<float>(c.fx()), static_cast<float>(c.fy()), static_cast<float>(c.cx()),
          static_cast<float>(c.cy()), static_cast<float>(c.K()(0, 1)), c.width(), c.height()};
}

PoseF pose_to_float(const Pose& T) {
  PoseF p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.r[3 * r + c] = static_cast<float>(T.linear()(r, c));
    p.t[r] = static_cast<float>(T.translation()[r]);
  }
  return p;
}

std::vector<ContourSample> make_template(const ContourTable& table, const Pose& T_cam_link, const Camera& camera,
                                         const ContourParams& params) {
  std::vector<ContourSample> out;
  ContourScratch scratch;
  sample_contours(table, pose_to_float(T_cam_link), pinhole_of(camera), static_cast<float>(params.spacing_px),
                  static_cast<float>(params.near_m), scratch, [](float, float, float, float, float) {}, &out);
  return out;
}

ChamferScore truncated_chamfer(const std::vector<ContourSample>& samples, const cv::Mat& distance, double inlier_px,
                               const cv::Mat* direction, float orientation_cos2) {
  ChamferScore r;
  double sum = 0;
  for (const auto& s : samples) {
    const int x = static_cast<int>(std::floor(s.px.x() + 0.5f)), y = static_cast<int>(std::floor(s.px.y() + 0.5f));
    if (x < 0 || y < 0 || x >= distance.cols || y >= distance.rows) continue;
    const double d = distance.at<float>(y, x);
    ++r.count;
    bool inlier = d <= inlier_px;
    if (inlier && direction) {
      const cv::Vec2f t = direction->at<cv::Vec2f>(y, x);
      inlier = along_edge(t[0], t[1], s.dir.x(), s.dir.y(), orientation_cos2);
    }
    if (inlier) ++r.inliers, sum += d;
    else sum += inlier_px;
  }
  r.score = r.count ? sum / r.count : inlier_px;
  return r;
}

double whole_size_score(const ChamferScore& s, size_t size, double outside, double weight) {
  if (size == 0) return outside * weight;
  const double n = static_cast<double>(size), in = std::min<double>(s.count, n);
  return (s.score * in + outside * (n - in)) / n * weight;
}

int samples_inside(const std::vector<ContourSample>& samples, int width, int height) {
  int inside = 0;
  for (const auto& s : samples)
    inside += s.px.x() >= -0.5f && s.px.y() >= -0.5f && s.px.x() < width - 0.5f && s.px.y() < height - 0.5f;
  return inside;
}

}  // namespace linktrack
