#include "distance_transform.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace linktrack::detail {

void edge_distance_transform(const cv::Mat& edges, float max_distance, const cv::Mat* at_edges, cv::Mat& distance,
                             cv::Mat* nearest) {
  CV_Assert(edges.type() == CV_8U && (at_edges == nullptr) == (nearest == nullptr));
  CV_Assert(!at_edges || (at_edges->type() == CV_32FC2 && at_edges->size() == edges.size() && at_edges->isContinuous()));
  const bool carry = at_edges != nullptr;
  const int W = edges.cols, H = edges.rows;
  constexpr int kNone = std::numeric_limits<int>::max();
  // Squared distances above max_d2 are clamped (in whole pixels: they are integers).
  const int max_d2 = static_cast<int>(std::min<double>(std::floor(static_cast<double>(max_distance) * max_distance),
                                                       static_cast<double>(W) * W + static_cast<double>(H) * H));
  // Down each column (a band of columns at a time, row by row, for the
  // cache): squared distance to the nearest edge pixel in it, and its row.
  // Kept between calls: fresh pages for every frame cost more than the transform.
  // (References: the workers below must see this thread's buffers, not their own.)
  thread_local std::vector<int> g_kept, row_of_kept;
  std::vector<int>& g = g_kept;
  std::vector<int>& row_of = row_of_kept;
  g.resize(static_cast<size_t>(W) * H);
  // Without a value to carry, the nearest rows need not be kept: the first
  // sweep's rows go where the second sweep puts the squared distances.
  if (carry) row_of.resize(static_cast<size_t>(W) * H);
  std::vector<int>& above = carry ? row_of : g;
  cv::parallel_for_(cv::Range(0, (W + 63) / 64), [&](const cv::Range& bands) {
    for (int band = bands.start; band < bands.end; ++band) {
      const int x0 = band * 64, x1 = std::min(W, x0 + 64);
      int last[64];
      std::fill(last, last + 64, -1);
      for (int y = 0; y < H; ++y) {
        const uchar* e = edges.ptr<uchar>(y);
        int* r = &above[static_cast<size_t>(y) * W];
        for (int x = x0; x < x1; ++x) {
          if (e[x]) last[x - x0] = y;
          r[x] = last[x - x0];
        }
      }
      std::fill(last, last + 64, -1);
      for (int y = H - 1; y >= 0; --y) {
        const uchar* e = edges.ptr<uchar>(y);
        int* r = &above[static_cast<size_t>(y) * W];
        int* gy = &g[static_cast<size_t>(y) * W];
        for (int x = x0; x < x1; ++x) {
          int& below = last[x - x0];
          if (e[x]) below = y;
          int best = r[x];
          if (below >= 0 && (best < 0 || below - y < y - best)) best = below;
          r[x] = best;
          // An edge pixel farther than max_distance down the column cannot be
          // the nearest of a pixel within max_distance: left out.
          gy[x] = best < 0 || (y - best) * (y - best) > max_d2 ? kNone : (y - best) * (y - best);
        }
      }
    }
  });
  // Along each row: the lower envelope of the parabolas (x - q)^2 + g(q).
  distance.create(H, W, CV_32F);
  if (carry) nearest->create(H, W, CV_32FC2);
  const cv::Vec2f* value = carry ? at_edges->ptr<cv::Vec2f>() : nullptr;
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    std::vector<int> v(W);
    std::vector<float> z(W + 1), h(W);  // h: g(q) + q^2
    for (int y = rows.start; y < rows.end; ++y) {
      const int* gy = &g[static_cast<size_t>(y) * W];
      float* out = distance.ptr<float>(y);
      cv::Vec2f* near = carry ? nearest->ptr<cv::Vec2f>(y) : nullptr;
      int k = -1;
      for (int q = 0; q < W; ++q) {
        if (gy[q] == kNone) continue;
        h[q] = static_cast<float>(gy[q] + q * q);
        float s = -std::numeric_limits<float>::infinity();
        while (k >= 0) {
          const int p = v[k];
          s = (h[q] - h[p]) / static_cast<float>(2 * (q - p));
          if (s > z[k]) break;
          --k;
        }
        ++k;
        v[k] = q;
        z[k] = k == 0 ? -std::numeric_limits<float>::infinity() : s;
        z[k + 1] = std::numeric_limits<float>::infinity();
      }
      if (k < 0) {  // no edge pixel within max_distance of the row
        for (int x = 0; x < W; ++x) {
          out[x] = max_distance;
          if (carry) near[x] = cv::Vec2f(0.f, 0.f);
        }
        continue;
      }
      for (int x = 0, j = 0; x < W; ++x) {
        while (z[j + 1] < x) ++j;
        const int q = v[j];
        const int d2 = (x - q) * (x - q) + gy[q];
        if (d2 > max_d2) {  // the envelope's parabolas are those within max_distance: the nearest may be another
          out[x] = max_distance;
          if (carry) near[x] = cv::Vec2f(0.f, 0.f);
          continue;
        }
        out[x] = std::min(max_distance, std::sqrt(static_cast<float>(d2)));
        if (carry) near[x] = value[static_cast<size_t>(row_of[static_cast<size_t>(y) * W + q]) * W + q];
      }
    }
  });
}

}  // namespace linktrack::detail
