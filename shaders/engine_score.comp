#version 450
// Template scoring (method steps 7-10 and 12): one invocation per (link,
// hypothesis). All invocations of a workgroup belong to the same link; pass 1
// walks the link's segment table in lock step (uniform loads, branches that
// mostly agree between neighbouring hypotheses), classifies each segment,
// samples the long contour segments and marks the short ones; pass 2 walks
// the chains of short contour segments and joins them into runs (claim 6).
//
// Mirrors sample_contours() in core/include/linktrack/contours_impl.h and
// score_one() in core/src/cpu/score_cpu.cpp operation by operation; `precise`
// stops the compiler from fusing multiplies and adds differently from the
// C++ reference, so both emit the same samples in the same order. Short
// edges are treated exactly as on the CPU (see contours.h).
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 32) in;

layout(std430, binding = 0) readonly buffer Segments { Segment segs[]; };
layout(std430, binding = 1) readonly buffer Links { LinkInfo links[]; };
layout(std430, binding = 2) readonly buffer Hypotheses { float hyp[]; };
layout(std430, binding = 3) readonly buffer Distance { float dist[]; };
layout(std430, binding = 4) readonly buffer OccDepth { float occ_depth[]; };
layout(std430, binding = 5) readonly buffer OccLabel { int occ_label[]; };
layout(std430, binding = 6) writeonly buffer Results { TemplateResult results[]; };
layout(std430, binding = 7) readonly buffer VertexOffsets { uint vertex_offsets[]; };
layout(std430, binding = 8) readonly buffer VertexSegments { uint vertex_segments[]; };
layout(std430, binding = 9) buffer Scratch { uint scratch[]; };

layout(push_constant) uniform Push { ScorePush pc; };

uint n_samples = 0u, n_inliers = 0u;
float dist_sum = 0.0;
int g_link;
float r[9];
float t0, t1, t2;

void emit(float u, float v, float z) {
  if (!(u >= -0.5 && u < float(pc.width) - 0.5 && v >= -0.5 && v < float(pc.height) - 0.5)) return;
  int x = min(pc.width - 1, int(floor(u + 0.5)));
  int y = min(pc.height - 1, int(floor(v + 0.5)));
  int idx = y * pc.width + x;
  if (pc.use_occlusion != 0) {
    int lab = occ_label[idx];
    if (lab >= 0 && lab != g_link && occ_depth[idx] < z - pc.occlusion_margin) return;
  }
  n_samples += 1u;
  float d = dist[idx];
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

void main() {
  g_link = int(gl_WorkGroupID.y);
  LinkInfo li = links[g_link];
  uint h = gl_GlobalInvocationID.x;
  if (h >= li.hyp_count) return;

  uint hb = (li.hyp_begin + h) * 12u;
  for (int k = 0; k < 9; ++k) r[k] = hyp[hb + uint(k)];
  t0 = hyp[hb + 9u]; t1 = hyp[hb + 10u]; t2 = hyp[hb + 11u];
  precise float c0 = -(r[0] * t0 + r[3] * t1 + r[6] * t2);
  precise float c1 = -(r[1] * t0 + r[4] * t1 + r[7] * t2);
  precise float c2 = -(r[2] * t0 + r[5] * t1 + r[8] * t2);
  float s = pc.spacing_px;
  uint short_base = (li.hyp_begin + h) * 2u * pc.scratch_words;
  uint used_base = short_base + pc.scratch_words;

  // Pass 1: classify in table order, sample long contour segments, mark short ones.
  uint word = 0u;
  for (uint i = 0u; i < li.seg_count; ++i) {
    Segment sg = segs[li.seg_begin + i];
    precise float e0 = sg.n0.x * c0 + sg.n0.y * c1 + sg.n0.z * c2;
    precise float e1 = sg.n1.x * c0 + sg.n1.y * c1 + sg.n1.z * c2;
    bool f0 = e0 > sg.d0;
    bool f1 = e1 > sg.d1;
    bool contour = (sg.v1 & SEGMENT_CREASE) != 0u ? (f0 || f1) : (f0 != f1);
    if (contour) {
      vec4 a = project_point(sg.p0);
      vec4 b = project_point(sg.p1);
      if (a.w != 0.0 && b.w != 0.0) {
        precise float du = b.x - a.x;
        precise float dv = b.y - a.y;
        precise float len = sqrt(du * du + dv * dv);
        if (len < s) {
          word |= 1u << (i & 31u);
        } else {
          int n = int(floor(len / s));
          for (int k = 0; k < n; ++k) {
            precise float tk = (float(k) + 0.5) / float(n);
            precise float t3 = tk * a.z / (tk * a.z + (1.0 - tk) * b.z);
            precise float z = a.z + t3 * (b.z - a.z);
            precise float u = a.x + tk * du;
            precise float v = a.y + tk * dv;
            emit(u, v, z);
          }
        }
      }
    }
    if ((i & 31u) == 31u || i + 1u == li.seg_count) {
      scratch[short_base + (i >> 5)] = word;
      scratch[used_base + (i >> 5)] = 0u;
      word = 0u;
    }
  }

  // Pass 2: chains of short contour segments, joined into runs.
  for (uint w = 0u; w < li.words; ++w) {
    uint avail = scratch[short_base + w] & ~scratch[used_base + w];
    while (avail != 0u) {
      uint cur = w * 32u + uint(findLSB(avail));
      uint entry = segs[li.seg_begin + cur].v0;
      bool run_open = false;
      precise float run_len = 0.0;
      float au = 0.0, av = 0.0, az = 0.0, bu = 0.0, bv = 0.0, bz = 0.0;
      for (;;) {
        scratch[used_base + (cur >> 5)] |= 1u << (cur & 31u);
        Segment sg = segs[li.seg_begin + cur];
        bool forward = sg.v0 == entry;
        uint exit_v = forward ? (sg.v1 & VERTEX_MASK) : sg.v0;
        vec4 a = project_point(forward ? sg.p0 : sg.p1);
        vec4 b = project_point(forward ? sg.p1 : sg.p0);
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
        uint k1 = vertex_offsets[li.vert_begin + exit_v + 1u];
        for (uint k = vertex_offsets[li.vert_begin + exit_v]; k < k1; ++k) {
          uint j = vertex_segments[li.adj_begin + k];
          uint sw = scratch[short_base + (j >> 5)] & ~scratch[used_base + (j >> 5)];
          if (((sw >> (j & 31u)) & 1u) != 0u) { next = j; break; }
        }
        if (next == li.seg_count) break;
        cur = next;
        entry = exit_v;
      }
      if (run_open && run_len >= 0.5 * s) emit(0.5 * (au + bu), 0.5 * (av + bv), 0.5 * (az + bz));
      avail = scratch[short_base + w] & ~scratch[used_base + w];
    }
  }

  TemplateResult res;
  res.samples = n_samples;
  res.inliers = n_inliers;
  res.sum = dist_sum;
  res.score = n_samples == 0u ? pc.inlier_px
                              : (dist_sum + pc.inlier_px * float(n_samples - n_inliers)) / float(n_samples);
  results[uint(g_link) * pc.stride + h] = res;
}
