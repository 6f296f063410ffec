#version 450
#extension GL_GOOGLE_include_directive : require
// Renderer passes 2 and 3 on one grid: invocations loop over the grid's list
// of bands (render_setup.comp); for each band of rows of a triangle, walk its
// samples row by row and test each exactly (64-bit integer edge functions
// stepped along the row, top-left rule).
//   kMode 0: depth[sample] = min(depth, z)            (float bits of z > 0 order like uints)
//            and list the 8x8-pixel tiles that hold covered samples;
//   kMode 1: ids[sample] = min(ids, triangle index) where z equals that minimum,
//            so equal depths go to the lowest index whatever the order of work.
// Both modes run this same code, so z is the same number in both.
#include "render.glsl"

layout(constant_id = 0) const uint kMode = 0u;
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Pieces { RasterTriangle pieces[]; };
layout(std430, binding = 1) readonly buffer Bands { uvec2 bands[]; };
layout(std430, binding = 2) buffer Counters { uint counters[]; };
layout(std430, binding = 3) buffer Depth { uint depth[]; };
layout(std430, binding = 4) buffer Ids { uint ids[]; };
layout(std430, binding = 5) buffer Tiles { uint tiles[]; };  // 1: listed
layout(std430, binding = 6) writeonly buffer TileList { uint tile_list[]; };
layout(push_constant) uniform Push {
  GridParams grid;
  uint grid_index, piece_capacity, band_capacity, band_shift;
  uint tiles_x, pad0, pad1, pad2;
} pc;

void rasterise(RasterTriangle r, int y_first, int y_last) {
  uint id = uint(r.xy2_id.z);
  ivec3 vx = ivec3(r.xy01.x, r.xy01.z, r.xy2_id.x), vy = ivec3(r.xy01.y, r.xy01.w, r.xy2_id.y);
  ivec3 dx = vx.yzx - vx, dy = vy.yzx - vy;  // edge k: v[k] -> v[k+1]
  ivec3 bias = ivec3(notEqual(r.xy2_id.www & ivec3(1, 2, 4), ivec3(0))) - 1;  // 0 owned, -1 not
  vec3 slope = vec3(dx) / vec3(mix(dy, ivec3(1), equal(dy, ivec3(0))));  // x per y along each edge
  // Per step of one sample along a row, each edge function changes by -dy * 256.
  ivec3 step_hi;
  uvec3 step_lo;
  for (int k = 0; k < 3; ++k) {
    int l;
    imulExtended(-dy[k], int(kSubpixelScale), step_hi[k], l);
    step_lo[k] = uint(l);
  }
  int covered_min = r.bounds.z + 1, covered_max = r.bounds.x - 1;

  for (int y = y_first; y <= y_last; ++y) {
    int Py = y << kSubpixelBits;
    // The row's span from the three edges in float, widened by more than its
    // rounding error: it only saves work, the exact test below decides.
    float xl = float(r.bounds.x), xr = float(r.bounds.z);
    for (int k = 0; k < 3; ++k) {
      float along = float(Py - vy[k]) * slope[k];
      float xc = (float(vx[k]) + along) * kInvSubpixelScale;
      float margin = 1.0 + (abs(float(vx[k])) + abs(along)) * (8.0 / 16777216.0) * kInvSubpixelScale;
      xl = dy[k] < 0 ? max(xl, xc - margin) : xl;  // inside lies at larger x
      xr = dy[k] > 0 ? min(xr, xc + margin) : xr;
    }
    int x_begin = int(ceil(min(xl, float(r.bounds.z + 1))));
    int x_end = int(floor(max(xr, float(r.bounds.x - 1))));
    // Edge functions (minus 1 where the edge does not own its samples) at the first sample.
    ivec3 e_hi;
    uvec3 e_lo;
    for (int k = 0; k < 3; ++k)
      cross64(dx[k], Py - vy[k], dy[k], (x_begin << kSubpixelBits) - vx[k], -bias[k], e_hi[k], e_lo[k]);
    uint row = uint(y * pc.grid.width);
    for (int x = x_begin; x <= x_end; ++x) {
      if (all(greaterThanEqual(e_hi, ivec3(0)))) {
        uint bits = floatBitsToUint(depth_at(pc.grid, r, x, y));
        uint i = row + uint(x);
        if (kMode == 0u) {
          if (bits < depth[i]) atomicMin(depth[i], bits);  // the read spares most atomics
          covered_min = min(covered_min, x);
          covered_max = max(covered_max, x);
        } else if (depth[i] == bits) {
          atomicMin(ids[i], id);
        }
      }
      uvec3 carry;
      e_lo = uaddCarry(e_lo, step_lo, carry);
      e_hi += step_hi + ivec3(carry);
    }
  }

  if (kMode == 0u) {
    // The band's rows lie in one row of tiles.
    int tile_samples = kTilePixels * pc.grid.samples_per_pixel;
    uint ty = uint(y_first / tile_samples);
    int tx_last = covered_min <= covered_max ? covered_max / tile_samples : -1;
    for (int tx = covered_min / tile_samples; tx <= tx_last; ++tx) {
      uint tile = ty * pc.tiles_x + uint(tx);
      if (atomicExchange(tiles[tile], 1u) == 0u) tile_list[atomicAdd(counters[kCountTiles], 1u)] = tile;
    }
  }
}

void main() {
  uint count = min(counters[kCountBands + pc.grid_index], pc.band_capacity);
  uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  for (uint k = gl_GlobalInvocationID.x; k < count; k += stride) {
    uvec2 band = bands[pc.grid_index * pc.band_capacity + k];
    RasterTriangle r = pieces[pc.grid_index * pc.piece_capacity + band.x];
    int first = int(band.y << pc.band_shift);
    rasterise(r, max(r.bounds.y, first), min(r.bounds.w, first + (1 << pc.band_shift) - 1));
  }
}
