// Structs shared by the template-engine kernels. C++ mirrors: PackedSegment
// (core/include/linktrack/contours.h) and core/src/vk/engine_structs.h, with
// static_asserts on their sizes.
#ifndef ENGINE_LAYOUT_GLSL
#define ENGINE_LAYOUT_GLSL

#define SEGMENT_CREASE 0x80000000u
#define VERTEX_MASK 0x7fffffffu

struct Segment {  // 64 bytes
  vec3 p0; uint v0;
  vec3 p1; uint v1;  // | SEGMENT_CREASE
  vec3 n0; float d0;
  vec3 n1; float d1;
};

struct LinkInfo {  // 32 bytes
  uint seg_begin; uint seg_count; uint hyp_begin; uint hyp_count;
  uint vert_begin; uint adj_begin; uint words; uint pad;
};

struct TemplateResult {  // 16 bytes
  uint samples; uint inliers; float sum; float score;
};

struct ScorePush {  // 64 bytes
  int width; int height; float fx; float fy;
  float cx; float cy; float skew; float spacing_px;
  float near_m; float inlier_px; float occlusion_margin; int use_occlusion;
  uint stride; int min_inliers; uint scratch_words; uint pad1;
};

#endif
