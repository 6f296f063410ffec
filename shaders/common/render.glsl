// The renderer's shared GLSL: buffer structs (C++ mirrors with static_asserts
// in core/src/render_internal.h), constants, and the steps that
// core/src/cpu/render_cpu.cpp repeats in C++ operation by operation. `precise`
// keeps the compiler from fusing or reordering the float arithmetic, so that
// an IEEE device reproduces the C++ reference to the bit.
//
// Written for lavapipe as much as for GPUs: lavapipe runs 8 invocations in
// SIMD lanes and executes both sides of every `if` (masked); only loops end
// early. So the passes loop over compact work lists instead of returning
// early, and variants are specialisation constants rather than branches.
// lavapipe also ends every loop of an invocation after 65535 iterations in
// all: work is cut into bands of rows and the host sizes dispatches so that
// no invocation gets near that (render.cpp).
#ifndef LINKTRACK_RENDER_GLSL
#define LINKTRACK_RENDER_GLSL

struct GridParams {  // a sample grid: its K, its size, and its samples per pixel side
  float fx, fy, skew, cx, cy;
  int width, height;
  int samples_per_pixel;
};

struct Triangle {
  uvec4 v_mesh;  // three vertex indices, mesh index
  vec4 normal;   // mesh frame
};

struct PoseRows {
  vec4 r[3];  // [R | t], row-major: p_cam = R p + t
};

struct MaterialParams {
  vec4 albedo_specular;  // RGB albedo, specular
  vec4 shininess;        // x: shininess
};

struct RasterTriangle {
  ivec4 xy01;    // snapped v0, v1 (1/256 sample), oriented: inside has positive edge functions
  ivec4 xy2_id;  // snapped v2, triangle index, top-left bit per edge (v0v1, v1v2, v2v0)
  ivec4 bounds;  // samples: min x, min y, max x, max y, inclusive, within the grid
  vec4 plane;    // 1/z = A (x - cx) + B (y - cy) + C over the grid: A, B, C
  vec4 range;    // min, max of 1/z over the vertices
};

// Counters (one small buffer): per grid g the triangles (kCountPieces + g) and
// the bands of rows (kCountBands + g) listed, then the tiles listed.
const uint kCountPieces = 0u, kCountBands = 2u, kCountTiles = 4u;

const float kNearZ = 0.01;
const float kSubpixelScale = 256.0;
const float kInvSubpixelScale = 0.00390625;  // 1/256, exact
const int kSubpixelBits = 8;
const float kGuardBandSamples = 2097152.0;   // 2^21
const uint kNoTriangle = 0xFFFFFFFFu;
const int kTilePixels = 8;  // shading works on the 8x8-pixel tiles that triangles may touch

vec3 to_camera(PoseRows P, vec3 p) {
  precise float x = ((P.r[0].x * p.x + P.r[0].y * p.y) + P.r[0].z * p.z) + P.r[0].w;
  precise float y = ((P.r[1].x * p.x + P.r[1].y * p.y) + P.r[1].z * p.z) + P.r[1].w;
  precise float z = ((P.r[2].x * p.x + P.r[2].y * p.y) + P.r[2].z * p.z) + P.r[2].w;
  return vec3(x, y, z);
}

// Where the segment from `inside` (z >= near) to `outside` crosses the near
// plane. Always interpolated from the inside end, so that two triangles that
// share the edge get the same point.
vec3 near_point(vec3 inside, vec3 outside) {
  precise float t = (kNearZ - inside.z) * (1.0 / (outside.z - inside.z));
  precise float x = inside.x + (outside.x - inside.x) * t;
  precise float y = inside.y + (outside.y - inside.y) * t;
  return vec3(x, y, kNearZ);
}

// Projects onto the grid and snaps to 1/256 sample; false beyond the guard
// band (or for non-finite input).
bool project_snapped(GridParams g, vec3 p, out ivec2 X, out float inv_z) {
  precise float w = 1.0 / p.z;
  precise float u = (g.fx * p.x + g.skew * p.y) * w + g.cx;
  precise float v = (g.fy * p.y) * w + g.cy;
  inv_z = w;
  bool inside = abs(u) < kGuardBandSamples && abs(v) < kGuardBandSamples;
  precise float us = inside ? u * kSubpixelScale : 0.0;
  precise float vs = inside ? v * kSubpixelScale : 0.0;
  X = ivec2(int(roundEven(us)), int(roundEven(vs)));
  return inside;
}

// a*b - c*d - bias exactly, as a 64-bit (hi, lo) pair (every term within 31
// bits). Edge functions need more than 32 bits and shaderInt64 is not
// universal, so products are split into 32-bit halves.
void cross64(int a, int b, int c, int d, int bias, out int hi, out uint lo) {
  int h1, l1, h2, l2;
  imulExtended(a, b, h1, l1);
  imulExtended(c, d, h2, l2);
  uint borrow1, borrow2;
  lo = usubBorrow(uint(l1), uint(l2), borrow1);
  hi = h1 - h2 - int(borrow1);
  lo = usubBorrow(lo, uint(bias), borrow2);
  hi -= int(borrow2);
}

bool positive_cross(int a, int b, int c, int d) {  // a*b - c*d > 0
  int hi;
  uint lo;
  cross64(a, b, c, d, 1, hi, lo);
  return hi >= 0;
}

// Top-left rule for an edge a -> b of a triangle oriented so that the inside
// has positive edge functions: a left edge (going up, y down) or a top edge
// (horizontal, going right) owns the samples on it.
bool top_left(ivec2 d) { return d.y < 0 || (d.y == 0 && d.x > 0); }

// 1/z over the grid from the triangle's plane in the camera frame, n.p = d
// with n = (b - a) x (c - a): along the sample's ray p = z (xn, yn, 1),
// 1/z = n.(xn, yn, 1) / d, linear in the sample's position. This is
// perspective-correct interpolation over the true triangle, not the snapped
// one, so depth does not move with the snapping.
vec3 inverse_depth_plane(GridParams g, vec3 a, vec3 b, vec3 c) {
  precise vec3 e1 = b - a, e2 = c - a;
  precise float nx = e1.y * e2.z - e1.z * e2.y;
  precise float ny = e1.z * e2.x - e1.x * e2.z;
  precise float nz = e1.x * e2.y - e1.y * e2.x;
  precise float d = (nx * a.x + ny * a.y) + nz * a.z;
  precise float inv_d = d != 0.0 ? 1.0 / d : 0.0;
  precise float inv_fx = 1.0 / g.fx, inv_fy = 1.0 / g.fy;
  precise float A = (nx * inv_fx) * inv_d;
  precise float B = ((ny - (nx * g.skew) * inv_fx) * inv_fy) * inv_d;
  precise float C = nz * inv_d;
  return vec3(A, B, C);
}

// Depth at sample (sx, sy), kept within the depth range of the vertices.
float depth_at(GridParams g, RasterTriangle r, int sx, int sy) {
  precise float iz = (r.plane.x * (float(sx) - g.cx) + r.plane.y * (float(sy) - g.cy)) + r.plane.z;
  precise float w = clamp(iz, r.range.x, r.range.y);
  precise float z = 1.0 / w;
  return z;
}

#endif
