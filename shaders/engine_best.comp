#version 450
// Each link's best template (method step 12): the lowest score among the
// templates with at least min_inliers inliers; ties go to the lowest index;
// -1 when none qualifies. One workgroup per link; the reference is
// select_best() in core/src/cpu/score_cpu.cpp.
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Links { LinkInfo links[]; };
layout(std430, binding = 1) readonly buffer Results { TemplateResult results[]; };
layout(std430, binding = 2) writeonly buffer Best { int best[]; };

layout(push_constant) uniform Push { ScorePush pc; };

shared float s_score[64];
shared int s_index[64];

// a beats b: lower score, or equal score and lower index; -1 never wins.
bool better(float sa, int ia, float sb, int ib) {
  if (ia < 0) return false;
  if (ib < 0) return true;
  return sa < sb || (sa == sb && ia < ib);
}

void main() {
  uint link = gl_WorkGroupID.x;
  uint tid = gl_LocalInvocationID.x;
  uint n = links[link].hyp_count;
  float bs = 0.0;
  int bi = -1;
  for (uint h = tid; h < n; h += 64u) {
    TemplateResult r = results[link * pc.stride + h];
    if (r.inliers < uint(pc.min_inliers)) continue;
    if (better(r.score, int(h), bs, bi)) { bs = r.score; bi = int(h); }
  }
  s_score[tid] = bs;
  s_index[tid] = bi;
  barrier();
  for (uint w = 32u; w > 0u; w >>= 1) {
    if (tid < w && better(s_score[tid + w], s_index[tid + w], s_score[tid], s_index[tid])) {
      s_score[tid] = s_score[tid + w];
      s_index[tid] = s_index[tid + w];
    }
    barrier();
  }
  if (tid == 0u) best[link] = s_index[0];
}
