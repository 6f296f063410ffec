#version 450
#extension GL_GOOGLE_include_directive : require
// Renderer pass 1, one invocation per mesh triangle: camera-frame vertices and
// normal, near-plane clip (a quad becomes two triangles), then for each grid
// (0: pixel centres, 1: supersampled) the snapped, oriented, bounded
// triangles ("pieces"), listed for the rasteriser together with their bands
// of 2^band_shift rows (bands start at multiples of that, so that a band lies
// within one row of shading tiles). Bands beyond band_capacity are counted but
// not stored: the host then grows the list and runs this again.
#include "render.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Vertices { vec4 vertices[]; };
layout(std430, binding = 1) readonly buffer Triangles { Triangle triangles[]; };
layout(std430, binding = 2) readonly buffer Poses { PoseRows poses[]; };
layout(std430, binding = 3) writeonly buffer Pieces { RasterTriangle pieces[]; };  // grid g from g * piece_capacity
layout(std430, binding = 4) writeonly buffer Normals { vec4 normals_cam[]; };
layout(std430, binding = 5) writeonly buffer Bands { uvec2 bands[]; };  // (piece, band), grid g from g * band_capacity
layout(std430, binding = 6) buffer Counters { uint counters[]; };
layout(push_constant) uniform Push {
  GridParams grid[2];
  uint num_triangles, num_grids, piece_capacity, band_capacity;
  uint band_shift[2];
  uint pad0, pad1;
} pc;

// The snapped, oriented, bounded triangle a b c on grid g; false when it
// covers no sample for sure (outside, no area, beyond the guard band).
bool setup_piece(GridParams g, vec3 a, vec3 b, vec3 c, uint id, out RasterTriangle r) {
  ivec2 X0, X1, X2;
  float w0, w1, w2;
  bool ok = project_snapped(g, a, X0, w0);
  ok = project_snapped(g, b, X1, w1) && ok;
  ok = project_snapped(g, c, X2, w2) && ok;
  // Orient so that the inside has positive edge functions (back faces too).
  ivec2 d1 = X1 - X0, d2 = X2 - X0;
  bool ccw = positive_cross(d1.x, d2.y, d1.y, d2.x);
  bool cw = positive_cross(d1.y, d2.x, d1.x, d2.y);
  ok = ok && (ccw || cw);  // else no area after snapping
  ivec2 Xt = X1;
  float wt = w1;
  X1 = cw ? X2 : X1;
  X2 = cw ? Xt : X2;
  w1 = cw ? w2 : w1;
  w2 = cw ? wt : w2;
  // Samples whose centre can be inside: ceil(min) .. floor(max), within the grid.
  ivec2 lo = min(min(X0, X1), X2), hi = max(max(X0, X1), X2);
  ivec4 bounds = ivec4((lo + (int(kSubpixelScale) - 1)) >> kSubpixelBits, hi >> kSubpixelBits);
  bounds.xy = max(bounds.xy, ivec2(0));
  bounds.zw = min(bounds.zw, ivec2(g.width - 1, g.height - 1));
  ok = ok && bounds.x <= bounds.z && bounds.y <= bounds.w;

  int owns = (top_left(X1 - X0) ? 1 : 0) | (top_left(X2 - X1) ? 2 : 0) | (top_left(X0 - X2) ? 4 : 0);
  r.xy01 = ivec4(X0, X1);
  r.xy2_id = ivec4(X2, int(id), owns);
  r.bounds = bounds;
  r.plane = vec4(inverse_depth_plane(g, a, b, c), 0.0);
  r.range = vec4(min(min(w0, w1), w2), max(max(w0, w1), w2), 0.0, 0.0);
  return ok;
}

// Lists the piece and its bands of rows for the rasteriser.
void emit(uint g, RasterTriangle r) {
  uint p = atomicAdd(counters[kCountPieces + g], 1u);
  pieces[g * pc.piece_capacity + p] = r;
  uint shift = pc.band_shift[g];
  uint first = uint(r.bounds.y) >> shift, n = (uint(r.bounds.w) >> shift) - first + 1u;
  uint e = atomicAdd(counters[kCountBands + g], n);
  for (uint i = 0u; i < n; ++i)
    if (e + i < pc.band_capacity) bands[g * pc.band_capacity + e + i] = uvec2(p, first + i);
}

void main() {
  uint t = gl_GlobalInvocationID.x;
  if (t >= pc.num_triangles) return;
  Triangle tri = triangles[t];
  PoseRows P = poses[tri.v_mesh.w];
  vec3 p0 = to_camera(P, vertices[tri.v_mesh.x].xyz);
  vec3 p1 = to_camera(P, vertices[tri.v_mesh.y].xyz);
  vec3 p2 = to_camera(P, vertices[tri.v_mesh.z].xyz);
  vec3 n = tri.normal.xyz;
  precise float nx = (P.r[0].x * n.x + P.r[0].y * n.y) + P.r[0].z * n.z;
  precise float ny = (P.r[1].x * n.x + P.r[1].y * n.y) + P.r[1].z * n.z;
  precise float nz = (P.r[2].x * n.x + P.r[2].y * n.y) + P.r[2].z * n.z;
  normals_cam[t] = vec4(nx, ny, nz, 0.0);

  // Near-plane clip. With one vertex a inside (then b, c in order): the
  // triangle a, X(a,b), X(a,c). With one vertex a outside: the quad
  // b, c, X(c,a), X(b,a) as two triangles fanned from b.
  bool in0 = p0.z >= kNearZ, in1 = p1.z >= kNearZ, in2 = p2.z >= kNearZ;
  int inside = int(in0) + int(in1) + int(in2);
  bool odd0 = inside == 1 ? in0 : !in0, odd1 = inside == 1 ? in1 : !in1;
  vec3 a = odd0 ? p0 : (odd1 ? p1 : p2);
  vec3 b = odd0 ? p1 : (odd1 ? p2 : p0);
  vec3 c = odd0 ? p2 : (odd1 ? p0 : p1);
  vec3 y1 = inside == 1 ? near_point(a, b) : near_point(c, a);
  vec3 y2 = inside == 1 ? near_point(a, c) : near_point(b, a);
  int pieces = inside == 3 ? 1 : (inside == 2 ? 2 : inside);
  for (uint g = 0; g < pc.num_grids; ++g)
    for (int k = 0; k < pieces; ++k) {
      vec3 q0 = inside == 3 ? p0 : (inside == 1 ? a : b);
      vec3 q1 = inside == 3 ? p1 : (inside == 1 ? y1 : (k == 0 ? c : y1));
      vec3 q2 = inside == 3 ? p2 : (inside == 1 ? y2 : (k == 0 ? y1 : y2));
      RasterTriangle r;
      if (setup_piece(pc.grid[g], q0, q1, q2, t, r)) emit(g, r);
    }
}
