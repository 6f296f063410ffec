// C++ mirrors of the structs in shaders/common/engine_layout.glsl.
#pragma once

#include <cstdint>

namespace linktrack::vk {

struct LinkInfoGpu {
  uint32_t seg_begin, seg_count, hyp_begin, hyp_count;
  uint32_t vert_begin, adj_begin, words, pad;
};
static_assert(sizeof(LinkInfoGpu) == 32, "LinkInfo must match GLSL");

struct TemplateResultGpu {
  uint32_t samples, inliers;
  float sum, score;
};
static_assert(sizeof(TemplateResultGpu) == 16, "TemplateResult must match GLSL");

struct ScorePushGpu {
  int32_t width, height;
  float fx, fy, cx, cy, skew, spacing_px;
  float near_m, inlier_px, occlusion_margin;
  int32_t use_occlusion;
  uint32_t stride;
  int32_t min_inliers;
  uint32_t scratch_words, pad1;
};
static_assert(sizeof(ScorePushGpu) == 64, "ScorePush must match GLSL");

}  // namespace linktrack::vk
