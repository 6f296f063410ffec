#version 450
#extension GL_GOOGLE_include_directive : require
// Renderer pass 4: 8x8 workgroups loop over the list of 8x8-pixel tiles that
// hold covered samples (listed by render_raster.comp), one invocation per
// pixel; other pixels keep what was filled in (colour: background, label: -1).
// kColor: shades the pixel's s*s samples (Blinn-Phong, one point light plus
// ambient) and averages them over the background already in `color`.
// Always: the pixel-centre grid's triangle index becomes the mesh label.
#include "render.glsl"

layout(constant_id = 0) const bool kColor = true;
layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, binding = 0) readonly buffer SampleDepth { uint sample_depth[]; };  // colour grid
layout(std430, binding = 1) readonly buffer SampleIds { uint sample_ids[]; };
layout(std430, binding = 2) readonly buffer CentreIds { uint centre_ids[]; };      // pixel-centre grid
layout(std430, binding = 3) readonly buffer Normals { vec4 normals_cam[]; };
layout(std430, binding = 4) readonly buffer Triangles { Triangle triangles[]; };
layout(std430, binding = 5) readonly buffer Materials { MaterialParams materials[]; };
layout(std430, binding = 6) buffer Color { uint color[]; };  // BGRA8, background on entry
layout(std430, binding = 7) writeonly buffer Labels { int labels[]; };
layout(std430, binding = 8) readonly buffer TileList { uint tile_list[]; };
layout(std430, binding = 9) readonly buffer Counters { uint counters[]; };
layout(push_constant) uniform Push {
  GridParams samples;  // the colour grid
  vec4 light_ambient;  // light position (camera frame), ambient
  vec4 light_color;
  uint width, height, supersample, pad;
} pc;

vec3 unpack_bgra(uint c) {
  return vec3(float((c >> 16) & 255u), float((c >> 8) & 255u), float(c & 255u)) * (1.0 / 255.0);
}

uint pack_bgra(vec3 rgb) {
  uvec3 q = uvec3(floor(clamp(rgb, 0.0, 1.0) * 255.0 + 0.5));
  return q.b | (q.g << 8) | (q.r << 16) | (255u << 24);
}

vec3 shade(uint id, float z, int sx, int sy) {
  GridParams g = pc.samples;
  // The sample's camera-frame point from its depth and the grid's K.
  precise float yn = (float(sy) - g.cy) * (1.0 / g.fy);
  precise float xn = (float(sx) - g.cx - g.skew * yn) * (1.0 / g.fx);
  vec3 p = vec3(xn * z, yn * z, z);
  vec3 n = normals_cam[id].xyz;
  vec3 V = normalize(-p);
  if (dot(n, V) < 0.0) n = -n;
  vec3 L = normalize(pc.light_ambient.xyz - p);
  float ndl = max(dot(n, L), 0.0);
  vec3 h = L + V;
  vec3 H = dot(h, h) > 0.0 ? normalize(h) : n;
  MaterialParams m = materials[triangles[id].v_mesh.w];
  float spec = ndl > 0.0 ? pow(max(dot(n, H), 0.0), m.shininess.x) : 0.0;
  vec3 albedo = m.albedo_specular.rgb;
  vec3 c = albedo * pc.light_ambient.w + pc.light_color.rgb * (albedo * ndl + m.albedo_specular.w * spec);
  return clamp(c, 0.0, 1.0);
}

void shade_pixel(int i, int j) {
  uint pixel = uint(i) * pc.width + uint(j);
  uint centre = centre_ids[pixel];
  if (centre != kNoTriangle) labels[pixel] = int(triangles[centre].v_mesh.w);
  if (!kColor) return;

  int s = int(pc.supersample);
  bool any = false;
  vec3 sum = vec3(0.0);
  vec3 bg = unpack_bgra(color[pixel]);
  for (int b = 0; b < s; ++b) {
    for (int a = 0; a < s; ++a) {
      int sx = j * s + a, sy = i * s + b;
      uint k = uint(sy * pc.samples.width + sx);
      uint id = sample_ids[k];
      any = any || id != kNoTriangle;
      sum += id == kNoTriangle ? bg : shade(id, uintBitsToFloat(sample_depth[k]), sx, sy);
    }
  }
  if (any) color[pixel] = pack_bgra(sum * (1.0 / float(s * s)));
}

void main() {
  uint count = counters[kCountTiles];
  uint tiles_x = (pc.width + uint(kTilePixels) - 1u) / uint(kTilePixels);
  for (uint k = gl_WorkGroupID.x; k < count; k += gl_NumWorkGroups.x) {
    uint tile = tile_list[k];
    int j = int(tile % tiles_x) * kTilePixels + int(gl_LocalInvocationID.x);
    int i = int(tile / tiles_x) * kTilePixels + int(gl_LocalInvocationID.y);
    if (j < int(pc.width) && i < int(pc.height)) shade_pixel(i, j);
  }
}
