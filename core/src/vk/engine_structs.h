// C++ mirrors of the structs and limits in shaders/common/engine_layout.glsl.
#pragma once

#include <cstdint>

namespace linktrack::vk {

constexpr uint32_t kMaxSegments = 65535;  // vertex indices and segment indices are 16-bit

struct LinkInfoGpu {
  uint32_t seg_count, hyp_begin, hyp_count, words;
  uint32_t vert_base, seg_base, adj_base, bounds_base;
  uint32_t plane_base, crease_count, pad1, pad2;
};
static_assert(sizeof(LinkInfoGpu) == 48, "LinkInfo must match GLSL");

struct TemplateResultGpu {
  uint32_t samples, inliers;
  float sum, score;
};
static_assert(sizeof(TemplateResultGpu) == 16, "TemplateResult must match GLSL");

struct ScorePushGpu {
  int32_t width, height;
  float fx, fy, cx, cy, skew, spacing_px;
  float near_m, inlier_px, occlusion_margin;
  uint32_t stride;
  int32_t min_inliers;
  uint32_t words, link, total_hyps;
  float orientation_cos2;
  uint32_t pad0, pad1, pad2;
};
static_assert(sizeof(ScorePushGpu) == 80, "ScorePush must match GLSL");

}  // namespace linktrack::vk
