// Structs and limits shared by the template-engine kernels. C++ mirrors:
// core/src/vk/engine_structs.h, with static_asserts on their sizes.
#ifndef ENGINE_LAYOUT_GLSL
#define ENGINE_LAYOUT_GLSL

struct TemplateResult {  // 16 bytes
  uint samples; uint inliers; float sum; float score;
};

struct LinkInfo {  // 48 bytes
  uint seg_count; uint hyp_begin; uint hyp_count; uint words;
  uint vert_base; uint seg_base; uint adj_base;  // the link's first entries in the shared tables
  uint bounds_base;  // its first word in the frame's bounds (contour_bounds.h)
  uint plane_base;  // its first uncertain segment in the frame's list of face planes
  uint crease_count;  // how many of its uncertain segments are creases (they come first)
  uint pad1; uint pad2;
};

struct ScorePush {  // 80 bytes
  int width; int height; float fx; float fy;
  float cx; float cy; float skew; float spacing_px;
  float near_m; float inlier_px; float occlusion_margin; uint stride;
  int min_inliers; uint words; uint link; uint total_hyps;
  float orientation_cos2; uint pad0; uint pad1; uint pad2;
};

#endif
