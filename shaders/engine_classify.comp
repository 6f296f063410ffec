#version 450
// Pass 1 of template scoring (method steps 7-8): which segments of a link
// are contours for each hypothesis. Only the segments whose class may differ
// between the link's hypotheses come here (contour_bounds.h, decided on the
// host per call); the score kernel merges their bits with the certain ones.
// One invocation per hypothesis; one dispatch per chunk of CHUNK of them,
// whose first comes in a push constant. Every lane reads the same entries at
// offsets built from push constants and constants only, which a SIMD device
// (lavapipe) turns into one scalar load shared by all lanes; the loop over
// the chunk is unrolled. Output: one bit per listed segment and hypothesis
// (1 = contour) in `bits`, in list order.
//
// Mirrors segment_is_contour() (core/include/linktrack/contours.h): a face
// is front-facing when dot(n, c) > d for the camera centre c in the link
// frame; a segment is a contour when it is a silhouette (faces disagree) or
// a crease with a front face.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "engine_layout.glsl"

// Workgroup size: a specialisation constant (the SIMD width on CPU devices, 64 on GPUs).
layout(local_size_x_id = 1) in;

// Per listed segment: plane of face 0, plane of face 1. Creases come first in
// the list, so a segment's kind is its position below crease_count.
layout(std140, binding = 0) uniform Chunk { vec4 seg_planes[2u * CHUNK]; };
layout(binding = 1) uniform samplerBuffer poses;  // 4 texels per hypothesis; the 4th: camera centre in the link frame
layout(binding = 2, r32ui) uniform writeonly uimageBuffer bits;

layout(push_constant) uniform Push { ClassifyPush pc; };

void main() {
  uint h = gl_GlobalInvocationID.x;
  uint hc = min(h, pc.hyp_count - 1u);
  vec3 c = texelFetch(poses, int(4u * (pc.hyp_begin + hc) + 3u)).xyz;
  float c0 = c.x, c1 = c.y, c2 = c.z;
  uint words[CHUNK / 32u];
  for (uint w = 0u; w < CHUNK / 32u; ++w) words[w] = 0u;
  // Unrolled by the compiler: the offsets are constants.
  [[unroll]] for (uint k = 0u; k < CHUNK; ++k) {
    vec4 pl0 = seg_planes[2u * k];
    vec4 pl1 = seg_planes[2u * k + 1u];
    bool crease = pc.seg_base + k < pc.crease_count;
    precise float e0 = pl0.x * c0 + pl0.y * c1 + pl0.z * c2;
    precise float e1 = pl1.x * c0 + pl1.y * c1 + pl1.z * c2;
    bool f0 = e0 > pl0.w;
    bool f1 = e1 > pl1.w;
    bool contour = crease ? (f0 || f1) : (f0 != f1);
    contour = contour && k < pc.seg_count;
    words[k / 32u] |= contour ? 1u << (k & 31u) : 0u;
  }
  if (h < pc.hyp_count)
    for (uint w = 0u; w < CHUNK / 32u; ++w)
      imageStore(bits, int((pc.hyp_begin + h) * pc.words + pc.seg_base / 32u + w), uvec4(words[w]));
}
