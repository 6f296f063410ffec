#version 450
// Template scoring (method steps 7 to 10 and 12): one invocation per
// hypothesis, one dispatch for all links (workgroup y: the link). The links'
// tables are texel buffers: lanes read different entries here, and
// texelFetch is a gather.
//
// Shaped for SIMD devices that run both sides of every branch (lavapipe):
// work is skipped only by loops that end early, so each pass loops over just
// what it needs. Pass 1 classifies only the segments whose class the host
// could not decide for all of the link's hypotheses at once
// (contour_bounds.h) and merges them with the certain contours. Pass 2 loops
// over the lane's contour bits: projection, the samples of long segments, a
// bit for short ones (without projecting those the host found short at
// every hypothesis). Pass 3 walks the chains of short contour
// segments and joins them into runs (claim 6). The distance image is a
// texel buffer (texelFetch: a gather); the occlusion and orientation tests
// are specialisation constants, compiled out when unused.
//
// Mirrors segment_is_contour() in core/include/linktrack/contours.h (a face
// is front-facing when dot(n, c) > d for the camera centre c in the link
// frame; a segment is a contour when it is a silhouette, faces disagreeing,
// or a crease with a front face), sample_contours() in
// core/include/linktrack/contours_impl.h and
// score_one() in core/src/cpu/score_cpu.cpp: the same expressions (`precise`
// so the compiler cannot fuse them differently), the same samples in the
// same order, so the counts and the sums agree. Short edges are treated
// exactly as on the CPU (see contours.h).
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

// Workgroup size: a specialisation constant (the SIMD width on CPU devices, 64 on GPUs).
layout(local_size_x_id = 1) in;
layout(constant_id = 0) const bool OCCLUSION = false;
layout(constant_id = 2) const bool ORIENTATION = false;  // oriented matching: along_edge() in contours.h

layout(binding = 0) uniform samplerBuffer vert_tex;   // per vertex: position, its adjacency (bits: first entry | count << 20)
layout(binding = 1) uniform usamplerBuffer seg_tex;   // per segment: v0 | v1 << 16
layout(binding = 2) uniform usamplerBuffer adj_tex;   // adjacency lists: segments at each vertex
layout(std430, binding = 3) readonly buffer Links { LinkInfo links[]; };
layout(binding = 4) uniform samplerBuffer poses;  // 4 texels per hypothesis: R rows | t, then the camera centre
layout(binding = 5) uniform samplerBuffer dist_tex;
layout(binding = 6) uniform samplerBuffer occ_depth_tex;
layout(binding = 7) uniform isamplerBuffer occ_label_tex;
layout(std430, binding = 8) writeonly buffer Results { TemplateResult results[]; };
layout(binding = 9) uniform samplerBuffer planes_tex;  // per uncertain segment: its two faces' planes
layout(binding = 10, r32ui) uniform uimageBuffer scratch;  // short contour segments not yet walked
// Per word of a link's bit sets: certain contours, uncertain segments, the
// position of its first uncertain segment in the link's list of them,
// segments short and visible at every hypothesis (contour_bounds.h).
layout(binding = 11) uniform usamplerBuffer bounds_tex;
layout(binding = 12) uniform samplerBuffer dir_tex;  // per pixel: unit tangent of the nearest edge

layout(push_constant) uniform Push { ScorePush pc; };

LinkInfo li;   // this invocation's link
uint link_id;
uint n_samples = 0u, n_inliers = 0u;
float dist_sum = 0.0;
float r[9];
float t0, t1, t2;

void emit(float u, float v, float z, float du, float dv) {
  if (!(u >= -0.5 && u < float(pc.width) - 0.5 && v >= -0.5 && v < float(pc.height) - 0.5)) return;
  int x = min(pc.width - 1, int(floor(u + 0.5)));
  int y = min(pc.height - 1, int(floor(v + 0.5)));
  int idx = y * pc.width + x;
  if (OCCLUSION) {
    int lab = texelFetch(occ_label_tex, idx).x;
    if (lab >= 0 && lab != int(link_id) && texelFetch(occ_depth_tex, idx).x < z - pc.occlusion_margin) return;
  }
  n_samples += 1u;
  float d = texelFetch(dist_tex, idx).x;
  bool inlier = d <= pc.inlier_px;
  if (ORIENTATION) {
    vec2 tg = texelFetch(dir_tex, idx).xy;
    precise float p = tg.x * du + tg.y * dv;
    precise float q = du * du + dv * dv;
    precise float lhs = p * p;
    precise float rhs = pc.orientation_cos2 * q;
    inlier = inlier && lhs >= rhs;
  }
  if (inlier) {
    n_inliers += 1u;
    dist_sum += d;
  }
}

// Pixel and depth of a link-frame point; w = 0 in front of the near plane.
vec4 project_point(vec3 p) {
  precise float x = r[0] * p.x + r[1] * p.y + r[2] * p.z + t0;
  precise float y = r[3] * p.x + r[4] * p.y + r[5] * p.z + t1;
  precise float z = r[6] * p.x + r[7] * p.y + r[8] * p.z + t2;
  if (z < pc.near_m) return vec4(0.0, 0.0, z, 0.0);
  precise float iz = 1.0 / z;
  precise float xn = x * iz;
  precise float yn = y * iz;
  precise float u = pc.fx * xn + pc.skew * yn + pc.cx;
  precise float v = pc.fy * yn + pc.cy;
  return vec4(u, v, z, 1.0);
}

// The link's tables (indices local to the link).
uint segment(uint i) { return texelFetch(seg_tex, int(li.seg_base + i)).x; }
uint adjacency(uint k) { return texelFetch(adj_tex, int(li.adj_base + k)).x; }
vec4 vertex(uint v) { return texelFetch(vert_tex, int(li.vert_base + v)); }

void main() {
  link_id = gl_WorkGroupID.y;
  li = links[link_id];
  if (gl_WorkGroupID.x * gl_WorkGroupSize.x >= li.hyp_count) return;  // past this link's hypotheses
  // Lanes past the link's last hypothesis run the last one and write nothing.
  uint h = gl_GlobalInvocationID.x;
  bool live = h < li.hyp_count;
  if (!live) h = li.hyp_count - 1u;
  uint g = li.hyp_begin + h;  // the hypothesis over all links

  vec4 q0 = texelFetch(poses, int(4u * g)), q1 = texelFetch(poses, int(4u * g + 1u)),
       q2 = texelFetch(poses, int(4u * g + 2u));
  r[0] = q0.x; r[1] = q0.y; r[2] = q0.z; t0 = q0.w;
  r[3] = q1.x; r[4] = q1.y; r[5] = q1.z; t1 = q1.w;
  r[6] = q2.x; r[7] = q2.y; r[8] = q2.z; t2 = q2.w;
  vec3 c = texelFetch(poses, int(4u * g + 3u)).xyz;  // the camera centre in the link frame
  float s = pc.spacing_px;
  // Scratch slots: one per hypothesis, then a workgroup's worth per link for the idle
  // lanes of its last workgroup (they redo the last hypothesis).
  uint slot = live ? g : pc.total_hyps + link_id * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  uint avail_base = slot * pc.words;

  // Pass 1 within pass 2, word by word: the word's uncertain segments are
  // classified, then its contour segments give samples of the long ones and
  // bits for the short ones.
  for (uint w = 0u; w < li.words; ++w) {
    uvec4 bw = texelFetch(bounds_tex, int(li.bounds_base + w));
    uint bits = bw.x;
    uint uncertain = bw.y;
    for (uint p = bw.z; uncertain != 0u; ++p) {  // p: the position in the link's list
      uint j = uint(findLSB(uncertain));
      uncertain &= uncertain - 1u;
      vec4 pl0 = texelFetch(planes_tex, int(2u * (li.plane_base + p)));
      vec4 pl1 = texelFetch(planes_tex, int(2u * (li.plane_base + p) + 1u));
      precise float e0 = pl0.x * c.x + pl0.y * c.y + pl0.z * c.z;
      precise float e1 = pl1.x * c.x + pl1.y * c.y + pl1.z * c.z;
      bool f0 = e0 > pl0.w;
      bool f1 = e1 > pl1.w;
      bool contour = p < li.crease_count ? (f0 || f1) : (f0 != f1);
      bits |= contour ? 1u << j : 0u;
    }
    uint shorts = bits & bw.w;  // no need to project these to know
    bits &= ~bw.w;
    while (bits != 0u) {
      uint k = uint(findLSB(bits));
      bits &= bits - 1u;
      uint sv = segment(w * 32u + k);
      vec4 a = project_point(vertex(sv & 0xffffu).xyz);
      vec4 b = project_point(vertex(sv >> 16).xyz);
      precise float du = b.x - a.x;
      precise float dv = b.y - a.y;
      precise float len = sqrt(du * du + dv * dv);
      bool visible = a.w != 0.0 && b.w != 0.0;
      shorts |= visible && len < s ? 1u << k : 0u;
      int n = visible && len >= s ? int(floor(len / s)) : 0;
      precise float step = 1.0 / float(n);
      for (int m = 0; m < n; ++m) {
        precise float tk = (float(m) + 0.5) * step;
        precise float t3 = tk * a.z / (tk * a.z + (1.0 - tk) * b.z);
        precise float z = a.z + t3 * (b.z - a.z);
        precise float u = a.x + tk * du;
        precise float v = a.y + tk * dv;
        emit(u, v, z, du, dv);
      }
    }
    imageStore(scratch, int(avail_base + w), uvec4(shorts));
  }

  // Pass 3: chains of short contour segments, joined into runs. One bit set
  // (short and not yet walked) stands for the reference's two; a segment's
  // entry vertex is the previous one's exit, so its projection is reused.
  for (uint w = 0u; w < li.words; ++w) {
    uint avail = imageLoad(scratch, int(avail_base + w)).x;
    while (avail != 0u) {
      uint cur = w * 32u + uint(findLSB(avail));
      uint entry = segment(cur) & 0xffffu;
      vec4 a = project_point(vertex(entry).xyz);
      bool run_open = false;
      precise float run_len = 0.0;
      float au = 0.0, av = 0.0, az = 0.0, bu = 0.0, bv = 0.0, bz = 0.0;
      for (;;) {
        int uw = int(avail_base + (cur >> 5));
        imageStore(scratch, uw, uvec4(imageLoad(scratch, uw).x & ~(1u << (cur & 31u))));
        uint sv = segment(cur);
        uint exit_v = (sv & 0xffffu) == entry ? sv >> 16 : sv & 0xffffu;
        vec4 pv = vertex(exit_v);
        vec4 b = project_point(pv.xyz);
        precise float du = b.x - a.x;
        precise float dv = b.y - a.y;
        precise float len = sqrt(du * du + dv * dv);
        if (run_open) {
          bu = b.x; bv = b.y; bz = b.z;
          run_len += len;
        } else {
          run_open = true;
          au = a.x; av = a.y; az = a.z; bu = b.x; bv = b.y; bz = b.z;
          run_len = len;
        }
        if (run_len > s) {
          emit(0.5 * (au + bu), 0.5 * (av + bv), 2.0 * az * bz / (az + bz), bu - au, bv - av);
          run_open = false;
        }
        // Next: the lowest-index unused short contour segment at the exit vertex.
        uint next = li.seg_count;
        uint adj = floatBitsToUint(pv.w);
        uint k1 = (adj & 0xfffffu) + (adj >> 20);
        for (uint k = adj & 0xfffffu; k < k1; ++k) {
          uint j = adjacency(k);
          if (((imageLoad(scratch, int(avail_base + (j >> 5))).x >> (j & 31u)) & 1u) != 0u) { next = j; break; }
        }
        if (next == li.seg_count) break;
        cur = next;
        entry = exit_v;
        a = b;
      }
      if (run_open && run_len >= 0.5 * s)
        emit(0.5 * (au + bu), 0.5 * (av + bv), 2.0 * az * bz / (az + bz), bu - au, bv - av);
      avail = imageLoad(scratch, int(avail_base + w)).x;
    }
  }

  if (!live) return;
  TemplateResult res;
  res.samples = n_samples;
  res.inliers = n_inliers;
  res.sum = dist_sum;
  res.score = n_samples == 0u ? pc.inlier_px
                              : (dist_sum + pc.inlier_px * float(n_samples - n_inliers)) / float(n_samples);
  results[link_id * pc.stride + h] = res;
}
