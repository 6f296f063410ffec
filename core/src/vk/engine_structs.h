// C++ mirrors of the structs and limits in shaders/common/engine_layout.glsl.
#pragma once

#include <cstdint>

namespace linktrack::vk {

constexpr uint32_t kMaxFaces = 4096, kMaxVertices = 4095, kMaxSegments = 8192, kMaxAdjacency = 32768;
constexpr uint32_t kSegCrease = 0x8000u;
constexpr uint32_t kUniformWindow = 65536;  // bytes each table's binding shows

struct LinkInfoGpu {
  uint32_t seg_count, hyp_begin, hyp_count, words;
};
static_assert(sizeof(LinkInfoGpu) == 16, "LinkInfo must match GLSL");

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
  uint32_t scratch_words, link;
};
static_assert(sizeof(ScorePushGpu) == 64, "ScorePush must match GLSL");

}  // namespace linktrack::vk
