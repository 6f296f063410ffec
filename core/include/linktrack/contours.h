// Contours and their sampling (method steps 7-10), on the CPU. This is the
// reference the device kernel (shaders/engine_score.comp) is held to: both
// walk the same packed segment table in the same order with the same float
// arithmetic, so they emit the same samples.
//
// For one link at one pose T_cam_link:
//  - type-1 occlusion: a face is front-facing when the camera centre lies on
//    the outer side of its plane;
//  - a segment is a contour when it is a silhouette (one adjacent face front,
//    the other back) or a visible crease (dihedral angle above crease_deg, a
//    border edge or a non-manifold edge, with a front-facing face);
//  - contours are projected with K (pinhole; images are undistorted first);
//  - sampling (claim 6): a contour segment at least spacing_px long gets
//    floor(len/spacing) samples at the centres of equal steps; shorter
//    contour segments are joined in order along the contour into runs until
//    a run is longer than spacing_px, and the midpoint of the run (of its two
//    ends) is the sample. A run cut short (the contour ends, turns into a
//    long segment or is hidden) still gives its midpoint when it is at least
//    spacing_px / 2 long, so no stretch of contour goes unsampled and
//    isolated specks add no points.
//    "In order along the contour": chains are walked from the lowest-index
//    short contour segment not yet used, leaving it at its second vertex;
//    at each vertex the walk takes the lowest-index unused short contour
//    segment that meets it. Long segments are sampled first, in table order;
//    then the chains, in the order they are found. Both paths follow exactly
//    this order, so they emit the same samples and sum the same distances.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "linktrack/camera.h"
#include "linktrack/mesh.h"
#include "linktrack/pose.h"

namespace linktrack {

struct ContourParams {
  double crease_deg = 35.0;  // dihedral angle above which an edge is a crease
  double spacing_px = 3.0;   // sample spacing s
  double near_m = 0.01;      // segments with an endpoint closer than this are dropped
};

// One segment as both paths read it (64 bytes, mirrored in GLSL).
struct PackedSegment {
  float p0[3];
  uint32_t v0;     // vertex index of p0
  float p1[3];
  uint32_t v1;     // vertex index of p1 | kSegmentCrease
  float n0[3];
  float d0;  // face plane: front-facing when dot(n0, c) > d0 for camera centre c
  float n1[3];
  float d1;
};
static_assert(sizeof(PackedSegment) == 64, "PackedSegment must match the GLSL struct");

// In PackedSegment::v1: a contour whenever a face is front-facing (crease,
// border or non-manifold edge) rather than only as a silhouette.
constexpr uint32_t kSegmentCrease = 0x80000000u;
constexpr uint32_t kVertexMask = 0x7fffffffu;

// A link's segment table packed for scoring (without its flat edges), with the segments meeting at
// each vertex (ascending; CSR: vertex_segments[vertex_offsets[v] ..
// vertex_offsets[v+1]]) for walking contour chains.
struct ContourTable {
  std::vector<PackedSegment> segments;
  std::vector<uint32_t> vertex_offsets;
  std::vector<uint32_t> vertex_segments;
  // The same numbers by face, as the device reads them: each face's plane
  // (normal, offset) and each segment's two faces (the one face twice for a
  // border edge).
  std::vector<std::array<float, 4>> face_planes;
  std::vector<std::array<uint32_t, 2>> segment_faces;
  std::vector<Eigen::Vector3f> vertices;
  uint32_t crease_count = 0;  // segments [0, crease_count) are creases, the rest smooth
  uint32_t words() const { return static_cast<uint32_t>((segments.size() + 31) / 32); }
};
// Edges between faces closer to coplanar than this are left out (never contours).
constexpr double kFlatDeg = 0.01;
ContourTable pack_contour_table(const Mesh& mesh, double crease_deg);

// Per-template scratch of the chain walk: two bit sets over the segments.
struct ContourScratch {
  std::vector<uint32_t> is_short, used;
};

// A camera as the kernels see it (pinhole, float).
struct PinholeF {
  float fx, fy, cx, cy, skew;
  int width, height;
};
PinholeF pinhole_of(const Camera& camera);

// A hypothesis as the kernels see it: rotation rows and translation, float.
struct PoseF {
  float r[9];  // row-major
  float t[3];
};
PoseF pose_to_float(const Pose& T);

// The camera centre in the link frame, c = -R^T t, in float (the face test
// is dot(n, c) > d); the device gets these numbers from the host.
inline std::array<float, 3> camera_centre(const PoseF& T) {
  const float* r = T.r;
  const float* t = T.t;
  return {-(r[0] * t[0] + r[3] * t[1] + r[6] * t[2]), -(r[1] * t[0] + r[4] * t[1] + r[7] * t[2]),
          -(r[2] * t[0] + r[5] * t[1] + r[8] * t[2])};
}

// The classification of one segment for camera centre c (link frame): a
// silhouette (one face front-facing, dot(n, c) > d, the other not) or a
// crease with a front-facing face. The expression both paths evaluate.
inline bool segment_is_contour(const PackedSegment& s, const std::array<float, 3>& c) {
  const bool f0 = s.n0[0] * c[0] + s.n0[1] * c[1] + s.n0[2] * c[2] > s.d0;
  const bool f1 = s.n1[0] * c[0] + s.n1[1] * c[1] + s.n1[2] * c[2] > s.d1;
  return (s.v1 & kSegmentCrease) ? (f0 || f1) : (f0 != f1);
}

// Oriented matching: a sample whose contour runs along (du, dv) agrees with
// an edge of unit tangent (tx, ty) when the angle between them is within the
// tolerance, (t . d)^2 >= cos^2 |d|^2 (no square root; the sign of the
// direction does not matter). Both scoring paths evaluate this expression.
inline bool along_edge(float tx, float ty, float du, float dv, float cos2) {
  const float p = tx * du + ty * dv;
  const float q = du * du + dv * dv;
  return p * p >= cos2 * q;
}
inline float orientation_cos2(double tolerance_deg) {
  const double c = std::cos(tolerance_deg * 3.14159265358979323846 / 180.0);
  return tolerance_deg >= 90.0 ? 0.f : static_cast<float>(c * c);
}

// One sample of a template.
struct ContourSample {
  Eigen::Vector2f px;     // pixel (0,0 = centre of the top-left pixel)
  Eigen::Vector2f dir;    // unit direction of the contour in the image
  Eigen::Vector3f model;  // the model point (link frame) it came from
  float depth;            // its camera-frame z, metres
};

// Calls emit(u, v, depth, du, dv) for each sample, in order, (du, dv) the
// direction of its contour (the segment, or a run's chord); also fills `out` with
// full samples when it is not null. The single CPU implementation of the
// sampling rule: scoring and template export both go through it.
template <class Emit>
void sample_contours(const ContourTable& table, const PoseF& T, const PinholeF& cam, float spacing_px,
                     float near_m, ContourScratch& scratch, Emit&& emit, std::vector<ContourSample>* out);

// A template's samples against a distance image at their nearest pixels, as
// the engine scores them: `count` samples inside the image, `inliers` within
// inlier_px (and along the edge when a direction image is given),
// `score` the mean of min(d, inlier_px) over the samples, outliers counting
// inlier_px (inlier_px when count is 0).
struct ChamferScore {
  double score = 0;
  int inliers = 0, count = 0;
};
ChamferScore truncated_chamfer(const std::vector<ContourSample>& samples, const cv::Mat& distance, double inlier_px,
                               const cv::Mat* direction = nullptr, float orientation_cos2 = 0.f);
// A template's score over its whole size, to compare a link at poses where
// it projects to different sample counts: the mean over its `size` samples,
// those not scored (outside the image) counting `outside`, times `weight`,
// the sample count that stands for the link at every pose compared. A link
// out of the image thus weighs outside * weight wherever it hangs.
double whole_size_score(const ChamferScore& s, size_t size, double outside, double weight);
// How many samples fall on a pixel of a width x height image.
int samples_inside(const std::vector<ContourSample>& samples, int width, int height);

// All samples of a template (CPU).
std::vector<ContourSample> make_template(const ContourTable& table, const Pose& T_cam_link, const Camera& camera,
                                         const ContourParams& params);

}  // namespace linktrack

#include "linktrack/contours_impl.h"
