#version 450
// Template scoring (method steps 7-10 and 12) for one link: one invocation
// per hypothesis, one dispatch per link with its tables bound at dynamic
// offsets, all links in one submission.
//
// Shaped for SIMD devices that run both sides of every branch (lavapipe):
// work is skipped only by loops that end early, so each pass loops over just
// what it needs. Pass 1 walks the whole segment table in lock step (all
// lanes read the same segment: one gather from a uniform buffer) and only
// classifies: back-face test of the two faces, silhouette or visible crease,
// one bit per segment. Pass 2 loops over each lane's contour bits:
// projection, the samples of long segments, a bit for short ones. Pass 3
// walks the chains of short contour segments and joins them into runs
// (claim 6). The distance image is a texel buffer (texelFetch: a gather).
//
// Mirrors sample_contours() in core/include/linktrack/contours_impl.h and
// score_one() in core/src/cpu/score_cpu.cpp: the same expressions (`precise`
// so the compiler cannot fuse them differently), the same samples in the
// same order, so the counts and the sums agree. Short edges are treated
// exactly as on the CPU (see contours.h).
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 32) in;

layout(std140, binding = 0) uniform Faces { vec4 planes[MAX_FACES]; };
layout(std140, binding = 1) uniform Vertices { vec4 verts[MAX_VERTICES + 1u]; };
layout(std140, binding = 2) uniform Segments { uvec4 segs2[MAX_SEGMENTS / 2u]; };
layout(std140, binding = 3) uniform Adjacency { uvec4 adj8[MAX_ADJACENCY / 8u]; };
layout(std430, binding = 4) readonly buffer Links { LinkInfo links[]; };
layout(std430, binding = 5) readonly buffer Hypotheses { float hyp[]; };
layout(binding = 6) uniform samplerBuffer dist_tex;
layout(binding = 7) uniform samplerBuffer occ_depth_tex;
layout(binding = 8) uniform isamplerBuffer occ_label_tex;
layout(std430, binding = 9) writeonly buffer Results { TemplateResult results[]; };
layout(binding = 10, r32ui) uniform uimageBuffer scratch;

layout(push_constant) uniform Push { ScorePush pc; };

uint n_samples = 0u, n_inliers = 0u;
float dist_sum = 0.0;
float r[9];
float t0, t1, t2;

void emit(float u, float v, float z) {
  if (!(u >= -0.5 && u < float(pc.width) - 0.5 && v >= -0.5 && v < float(pc.height) - 0.5)) return;
  int x = min(pc.width - 1, int(floor(u + 0.5)));
  int y = min(pc.height - 1, int(floor(v + 0.5)));
  int idx = y * pc.width + x;
  if (pc.use_occlusion != 0) {
    int lab = texelFetch(occ_label_tex, idx).x;
    if (lab >= 0 && lab != int(pc.link) && texelFetch(occ_depth_tex, idx).x < z - pc.occlusion_margin) return;
  }
  n_samples += 1u;
  float d = texelFetch(dist_tex, idx).x;
  if (d <= pc.inlier_px) {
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
  precise float u = pc.fx * (x / z) + pc.skew * (y / z) + pc.cx;
  precise float v = pc.fy * (y / z) + pc.cy;
  return vec4(u, v, z, 1.0);
}

uvec2 segment(uint i) {
  uvec4 q = segs2[i >> 1];
  return (i & 1u) != 0u ? q.zw : q.xy;
}
uint adjacency(uint k) {
  uvec4 q = adj8[k >> 3];
  uint w = (k & 4u) != 0u ? ((k & 2u) != 0u ? q.w : q.z) : ((k & 2u) != 0u ? q.y : q.x);
  return (k & 1u) != 0u ? (w >> 16) : (w & 0xffffu);
}
bool bit(uint base, uint i) { return ((imageLoad(scratch, int(base + (i >> 5))).x >> (i & 31u)) & 1u) != 0u; }

void main() {
  LinkInfo li = links[pc.link];
  // Lanes past the link's last hypothesis run the last one and write nothing.
  uint h = gl_GlobalInvocationID.x;
  bool live = h < li.hyp_count;
  if (!live) h = li.hyp_count - 1u;

  uint hb = (li.hyp_begin + h) * 12u;
  for (int k = 0; k < 9; ++k) r[k] = hyp[hb + uint(k)];
  t0 = hyp[hb + 9u]; t1 = hyp[hb + 10u]; t2 = hyp[hb + 11u];
  precise float c0 = -(r[0] * t0 + r[3] * t1 + r[6] * t2);
  precise float c1 = -(r[1] * t0 + r[4] * t1 + r[7] * t2);
  precise float c2 = -(r[2] * t0 + r[5] * t1 + r[8] * t2);
  float s = pc.spacing_px;
  uint contour_base = (pc.link * gl_NumWorkGroups.x * gl_WorkGroupSize.x + gl_GlobalInvocationID.x) * 3u * pc.scratch_words;
  uint short_base = contour_base + pc.scratch_words;
  uint used_base = short_base + pc.scratch_words;

  // Pass 1: classify, in lock step over the table.
  uint word = 0u;
  for (uint i = 0u; i < li.seg_count; ++i) {
    uvec2 sd = segment(i);
    vec4 pl0 = planes[sd.x & 0x7fffu];
    vec4 pl1 = planes[sd.x >> 16];
    precise float e0 = pl0.x * c0 + pl0.y * c1 + pl0.z * c2;
    precise float e1 = pl1.x * c0 + pl1.y * c1 + pl1.z * c2;
    bool f0 = e0 > pl0.w;
    bool f1 = e1 > pl1.w;
    bool contour = (sd.x & SEG_CREASE) != 0u ? (f0 || f1) : (f0 != f1);
    word |= contour ? 1u << (i & 31u) : 0u;
    if ((i & 31u) == 31u || i + 1u == li.seg_count) {
      imageStore(scratch, int(contour_base + (i >> 5)), uvec4(word));
      word = 0u;
    }
  }

  // Pass 2: each lane's contour segments: samples of the long ones, bits for the short ones.
  for (uint w = 0u; w < li.words; ++w) {
    uint bits = imageLoad(scratch, int(contour_base + w)).x;
    uint shorts = 0u;
    while (bits != 0u) {
      uint k = uint(findLSB(bits));
      bits &= bits - 1u;
      uvec2 sd = segment(w * 32u + k);
      vec4 a = project_point(verts[sd.y & 0xffffu].xyz);
      vec4 b = project_point(verts[sd.y >> 16].xyz);
      precise float du = b.x - a.x;
      precise float dv = b.y - a.y;
      precise float len = sqrt(du * du + dv * dv);
      bool visible = a.w != 0.0 && b.w != 0.0;
      shorts |= visible && len < s ? 1u << k : 0u;
      int n = visible && len >= s ? int(floor(len / s)) : 0;
      for (int m = 0; m < n; ++m) {
        precise float tk = (float(m) + 0.5) / float(n);
        precise float t3 = tk * a.z / (tk * a.z + (1.0 - tk) * b.z);
        precise float z = a.z + t3 * (b.z - a.z);
        precise float u = a.x + tk * du;
        precise float v = a.y + tk * dv;
        emit(u, v, z);
      }
    }
    imageStore(scratch, int(short_base + w), uvec4(shorts));
    imageStore(scratch, int(used_base + w), uvec4(0u));
  }

  // Pass 3: chains of short contour segments, joined into runs.
  for (uint w = 0u; w < li.words; ++w) {
    uint avail = imageLoad(scratch, int(short_base + w)).x & ~imageLoad(scratch, int(used_base + w)).x;
    while (avail != 0u) {
      uint cur = w * 32u + uint(findLSB(avail));
      uint entry = segment(cur).y & 0xffffu;
      bool run_open = false;
      precise float run_len = 0.0;
      float au = 0.0, av = 0.0, az = 0.0, bu = 0.0, bv = 0.0, bz = 0.0;
      for (;;) {
        int uw = int(used_base + (cur >> 5));
        imageStore(scratch, uw, uvec4(imageLoad(scratch, uw).x | (1u << (cur & 31u))));
        uvec2 sd = segment(cur);
        uint sv0 = sd.y & 0xffffu, sv1 = sd.y >> 16;
        bool forward = sv0 == entry;
        uint exit_v = forward ? sv1 : sv0;
        vec4 a = project_point(verts[forward ? sv0 : sv1].xyz);
        vec4 b = project_point(verts[forward ? sv1 : sv0].xyz);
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
          emit(0.5 * (au + bu), 0.5 * (av + bv), 0.5 * (az + bz));
          run_open = false;
        }
        // Next: the lowest-index unused short contour segment at the exit vertex.
        uint next = li.seg_count;
        uint k1 = floatBitsToUint(verts[exit_v + 1u].w);
        for (uint k = floatBitsToUint(verts[exit_v].w); k < k1; ++k) {
          uint j = adjacency(k);
          if (bit(short_base, j) && !bit(used_base, j)) { next = j; break; }
        }
        if (next == li.seg_count) break;
        cur = next;
        entry = exit_v;
      }
      if (run_open && run_len >= 0.5 * s) emit(0.5 * (au + bu), 0.5 * (av + bv), 0.5 * (az + bz));
      avail = imageLoad(scratch, int(short_base + w)).x & ~imageLoad(scratch, int(used_base + w)).x;
    }
  }

  if (!live) return;
  TemplateResult res;
  res.samples = n_samples;
  res.inliers = n_inliers;
  res.sum = dist_sum;
  res.score = n_samples == 0u ? pc.inlier_px
                              : (dist_sum + pc.inlier_px * float(n_samples - n_inliers)) / float(n_samples);
  results[pc.link * pc.stride + h] = res;
}
