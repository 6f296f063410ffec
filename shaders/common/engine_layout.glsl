// Structs and limits shared by the template-engine kernels. C++ mirrors:
// core/src/vk/engine_structs.h, with static_asserts on their sizes.
#ifndef ENGINE_LAYOUT_GLSL
#define ENGINE_LAYOUT_GLSL

// Segments classified per dispatch of engine_classify.comp.
#define CHUNK 128u

// A link's tables live in uniform buffers (64 KiB windows).
#define MAX_VERTICES 4095u   // vec4 (position, first adjacency entry) each, plus one end marker
#define MAX_SEGMENTS 16384u  // v0 | v1 << 16 each, four per uvec4
#define MAX_ADJACENCY 32768u // uint16 segment indices, eight per uvec4

#define SEG_CREASE 1u        // a contour whenever a face is front-facing

struct TemplateResult {  // 16 bytes
  uint samples; uint inliers; float sum; float score;
};

struct LinkInfo {  // 16 bytes
  uint seg_count; uint hyp_begin; uint hyp_count; uint words;
};

struct ClassifyPush {  // 32 bytes
  uint seg_base; uint seg_count; uint hyp_begin; uint hyp_count;
  uint words; uint pad0; uint pad1; uint pad2;
};

struct ScorePush {  // 64 bytes
  int width; int height; float fx; float fy;
  float cx; float cy; float skew; float spacing_px;
  float near_m; float inlier_px; float occlusion_margin; uint stride;
  int min_inliers; uint words; uint link; uint total_hyps;
};

#endif
