// Structs and limits shared by the template-engine kernels. C++ mirrors:
// core/src/vk/engine_structs.h, with static_asserts on their sizes.
#ifndef ENGINE_LAYOUT_GLSL
#define ENGINE_LAYOUT_GLSL

// A link's tables live in uniform buffers (64 KiB windows): on lavapipe a
// uniform-buffer load at a uniform offset is one scalar load for all lanes.
#define MAX_FACES 4096u      // vec4 plane (normal, offset) each
#define MAX_VERTICES 4095u   // vec4 (position, first adjacency entry) each, plus one end marker
#define MAX_SEGMENTS 8192u   // uvec2 each, two per uvec4
#define MAX_ADJACENCY 32768u // uint16 segment indices, eight per uvec4

#define SEG_CREASE 0x8000u   // in the face word: a contour whenever a face is front-facing

struct TemplateResult {  // 16 bytes
  uint samples; uint inliers; float sum; float score;
};

struct LinkInfo {  // 16 bytes
  uint seg_count; uint hyp_begin; uint hyp_count; uint words;
};

struct ScorePush {  // 64 bytes
  int width; int height; float fx; float fy;
  float cx; float cy; float skew; float spacing_px;
  float near_m; float inlier_px; float occlusion_margin; int use_occlusion;
  uint stride; int min_inliers; uint scratch_words; uint link;
};

#endif
