// Image edges: undistort, Canny, group into chains, distance transform.
#include "linktrack/edges.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "linktrack/error.h"
#include "distance_transform.h"

namespace linktrack {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

void check_params(const EdgeParams& p) {
  auto bad = [](const std::string& field, const std::string& why) {
    throw FormatError("EdgeParams." + field + ": " + why);
  };
  if (!std::isfinite(p.blur_sigma) || p.blur_sigma < 0) bad("blur_sigma", "must be >= 0 (0 = no blur)");
  if (!std::isfinite(p.canny_low) || p.canny_low < 0) bad("canny_low", "must be >= 0");
  if (!std::isfinite(p.canny_high) || p.canny_high < p.canny_low) bad("canny_high", "must be >= canny_low");
  if (p.min_segment_px < 0) bad("min_segment_px", "must be >= 0");
  if (!std::isfinite(p.max_distance_px) || p.max_distance_px <= 0) bad("max_distance_px", "must be positive");
  if (!std::isfinite(p.min_contrast) || p.min_contrast < 0) bad("min_contrast", "must be >= 0");
}

// Bands of rows for the parallel passes: a few per core (the cores of a
// busy machine come and go), none thinner than 16 rows.
int row_bands(int rows) { return std::max(1, std::min(rows / 16, 4 * cv::getNumThreads())); }
cv::Range band(int b, int rows) {
  const int n = row_bands(rows);
  return cv::Range(b * rows / n, (b + 1) * rows / n);
}

// Groups the 8-connected pixels of a binary edge map and keeps the groups
// of at least min_pixels pixels (255 in `kept`). The rows are cut into
// bands, one flood fill per band from each unvisited edge pixel (it touches
// only edge pixels and their neighbours: little work on the few pixels
// Canny marks, less than cv::connectedComponentsWithStats or
// cv::findContours do). The bands run in parallel; then the groups
// that meet across a band's first row are joined (union-find), so the
// groups, their sizes and `kept` are those of one fill over the whole image.
void group_edges(const cv::Mat& edges, int min_pixels, cv::Mat& kept, int& pixels, int& groups, int& dropped) {
  const int W = edges.cols, H = edges.rows, PW = W + 2;
  const int n_bands = row_bands(H);
  // label: the group of each edge pixel (read only at edge pixels); a band's
  // groups are numbered from its row offset times W, so labels never collide.
  // (References: the workers below must see this thread's buffers, not their own.)
  thread_local cv::Mat label_kept;
  thread_local std::vector<int> size_kept;  // pixels per label (band-local groups)
  cv::Mat& label = label_kept;
  std::vector<int>& size = size_kept;
  label.create(H, W, CV_32S);
  size.resize(static_cast<size_t>(W) * H + 1);
  std::vector<int> band_groups(n_bands);
  auto band_rows = [&](int b) { return band(b, H); };
  cv::parallel_for_(cv::Range(0, n_bands), [&](const cv::Range& bands) {
    std::vector<uint8_t> todo;
    std::vector<int> stack, members;
    for (int b = bands.start; b < bands.end; ++b) {
      const cv::Range rows = band_rows(b);
      const int BH = rows.size();
      // Padded copy of the band: 1 = unvisited edge pixel, 0 = background or
      // visited; the frame of zeros removes the bounds checks from the walk
      // and keeps it inside the band.
      todo.assign(static_cast<size_t>(PW) * (BH + 2), 0);
      for (int y = 0; y < BH; ++y) {
        const uint8_t* e = edges.ptr<uint8_t>(rows.start + y);
        uint8_t* t = &todo[static_cast<size_t>(y + 1) * PW + 1];
        for (int x = 0; x < W; ++x) t[x] = e[x] != 0;
      }
      const int offsets[8] = {-PW - 1, -PW, -PW + 1, -1, 1, PW - 1, PW, PW + 1};
      const int base = rows.start * W;
      int next = base;
      for (int y = 0; y < BH; ++y) {
        for (int x = 0; x < W; ++x) {
          const int start = (y + 1) * PW + x + 1;
          if (!todo[start]) continue;
          todo[start] = 0;
          stack.assign(1, start);
          members.clear();
          while (!stack.empty()) {
            const int q = stack.back();
            stack.pop_back();
            members.push_back(q);
            for (int o : offsets)
              if (todo[q + o]) {
                todo[q + o] = 0;
                stack.push_back(q + o);
              }
          }
          for (int q : members) label.at<int>(rows.start + q / PW - 1, q % PW - 1) = next;
          size[next++] = static_cast<int>(members.size());
        }
      }
      band_groups[b] = next - base;
    }
  });
  // Join the groups that touch across each band's first row.
  std::vector<int> parent;  // over the labels in use, by their rank in `ids`
  std::vector<int> ids;
  for (int b = 0; b < n_bands; ++b)
    for (int i = 0; i < band_groups[b]; ++i) ids.push_back(band_rows(b).start * W + i);
  std::vector<int> rank_of_first(n_bands);  // rank of a band's first label in `ids`
  for (int b = 0, r = 0; b < n_bands; r += band_groups[b++]) rank_of_first[b] = r;
  parent.resize(ids.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  // A label's rank: its band's first rank plus its offset within the band.
  std::vector<int> band_of_row(H);
  for (int b = 0; b < n_bands; ++b)
    for (int y = band_rows(b).start; y < band_rows(b).end; ++y) band_of_row[y] = b;
  auto rank_of = [&](int lab, int y) {
    const int b = band_of_row[y];
    return rank_of_first[b] + (lab - band_rows(b).start * W);
  };
  auto find = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (int b = 1; b < n_bands; ++b) {
    const int y = band_rows(b).start;
    const uint8_t* e = edges.ptr<uint8_t>(y);
    const uint8_t* up = edges.ptr<uint8_t>(y - 1);
    const int* l = label.ptr<int>(y);
    const int* lu = label.ptr<int>(y - 1);
    for (int x = 0; x < W; ++x) {
      if (!e[x]) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        const int xu = x + dx;
        if (xu < 0 || xu >= W || !up[xu]) continue;
        const int a = find(rank_of(l[x], y)), c = find(rank_of(lu[xu], y - 1));
        if (a != c) parent[std::max(a, c)] = std::min(a, c);
      }
    }
  }
  std::vector<int> total(ids.size(), 0);
  for (size_t i = 0; i < ids.size(); ++i) total[find(static_cast<int>(i))] += size[ids[i]];
  pixels = groups = dropped = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    if (find(static_cast<int>(i)) != static_cast<int>(i)) continue;
    if (total[i] < min_pixels) {
      ++dropped;
    } else {
      ++groups;
      pixels += total[i];
    }
  }
  // keep[rank]: the label's joined group is long enough.
  std::vector<uint8_t> keep(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) keep[i] = total[find(static_cast<int>(i))] >= min_pixels ? 255 : 0;
  cv::parallel_for_(cv::Range(0, n_bands), [&](const cv::Range& bands) {
    for (int b = bands.start; b < bands.end; ++b) {
      const cv::Range rows = band_rows(b);
      const int first = rank_of_first[b] - rows.start * W;
      for (int y = rows.start; y < rows.end; ++y) {
        const uint8_t* e = edges.ptr<uint8_t>(y);
        const int* l = label.ptr<int>(y);
        uint8_t* k = kept.ptr<uint8_t>(y);
        for (int x = 0; x < W; ++x) k[x] = e[x] ? keep[first + l[x]] : 0;
      }
    }
  });
}

// Sets the pixels of m outside roi to v (those inside are written after).
void fill_outside(cv::Mat& m, cv::Rect roi, const cv::Scalar& v) {
  m.rowRange(0, roi.y).setTo(v);
  m.rowRange(roi.y + roi.height, m.rows).setTo(v);
  m(cv::Rect(0, roi.y, roi.x, roi.height)).setTo(v);
  m(cv::Rect(roi.x + roi.width, roi.y, m.cols - roi.x - roi.width, roi.height)).setTo(v);
}

// A result buffer: the one handed out last time when its caller has let it
// go (refilling is cheaper than fresh pages), else a new one.
cv::Mat& reusable(cv::Mat& held, cv::Size size, int type) {
  if (held.u && held.u->refcount > 1) held.release();
  held.create(size, type);
  return held;
}

// This thread's buffers between calls: the intermediates, and the results
// last handed out (reused by reusable()).
struct EdgeBuffers {
  cv::Mat grey, colour, undistorted, smooth, dx3, dy3, dx, dy, canny;
  cv::Mat out_grey, out_edges, out_distance, out_direction;
};
EdgeBuffers& buffers() {
  thread_local EdgeBuffers b;
  return b;
}

}  // namespace

EdgeExtractor::EdgeExtractor(const Camera& camera, const EdgeParams& params)
    : camera_(camera), pinhole_(camera.undistorted()), params_(params) {
  check_params(params);
  if (camera.has_distortion()) {
    cv::Mat K(3, 3, CV_64F), D(1, static_cast<int>(camera.dist().size()), CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K.at<double>(r, c) = camera.K()(r, c);
    for (size_t i = 0; i < camera.dist().size(); ++i) D.at<double>(0, static_cast<int>(i)) = camera.dist()[i];
    // Same K as the new camera matrix: the undistorted image keeps the
    // camera's focal length and centre, so templates project with plain K.
    // Fixed-point maps (CV_16SC2) make remap about twice as fast as float maps.
    cv::initUndistortRectifyMap(K, D, cv::noArray(), K, cv::Size(camera.width(), camera.height()), CV_16SC2,
                                map1_, map2_);
  }
}

namespace {

// The unit tangent (along the edge) at each edge pixel, from the gradient
// there. Only edge pixels are written: the transform reads the values of
// edge pixels alone, so the rest is left as it was (clearing it cost as
// much as the tangents). The buffer is kept between calls (fresh pages cost).
const cv::Mat& edge_tangents(const cv::Mat& edges, const cv::Mat& dx, const cv::Mat& dy) {
  thread_local cv::Mat t;
  t.create(edges.size(), CV_32FC2);
  cv::Mat& out = t;  // the workers write this thread's buffer
  cv::parallel_for_(cv::Range(0, edges.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const uchar* e = edges.ptr<uchar>(y);
      const short* gx = dx.ptr<short>(y);
      const short* gy = dy.ptr<short>(y);
      cv::Vec2f* o = out.ptr<cv::Vec2f>(y);
      for (int x = 0; x < edges.cols; ++x) {
        if (!e[x]) continue;
        const float len = std::hypot(static_cast<float>(gx[x]), static_cast<float>(gy[x]));
        o[x] = len > 0.f ? cv::Vec2f(-gy[x] / len, gx[x] / len) : cv::Vec2f(0.f, 0.f);
      }
    }
  });
  return t;
}

}  // namespace

EdgeResult EdgeExtractor::failed(std::string problem) const {
  EdgeResult r;
  const cv::Size size(camera_.width(), camera_.height());
  r.grey = cv::Mat::zeros(size, CV_8U);
  r.edges = cv::Mat::zeros(size, CV_8U);
  r.distance = cv::Mat(size, CV_32F, cv::Scalar(params_.max_distance_px));
  if (params_.directions) r.direction = cv::Mat(size, CV_32FC2, cv::Scalar(0.f, 0.f));
  r.ok = false;
  r.problem = std::move(problem);
  return r;
}

EdgeResult EdgeExtractor::process(const cv::Mat& image, cv::Rect roi) const {
  const auto t_start = Clock::now();
  const std::string expected = std::to_string(camera_.width()) + "x" + std::to_string(camera_.height());
  if (image.empty()) return failed("empty image");
  if (image.depth() != CV_8U)
    return failed("image is not 8-bit (OpenCV depth " + std::to_string(image.depth()) + ")");
  if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)
    return failed("image has " + std::to_string(image.channels()) + " channels, expected 1, 3 or 4");
  // A wrong size is reported rather than thrown: it is a property of the
  // frame at hand (a corrupt or mixed-up file), and the tracker must go on.
  if (image.cols != camera_.width() || image.rows != camera_.height())
    return failed("image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", the camera is " +
                  expected);

  EdgeResult r;
  EdgeBuffers& buf = buffers();
  auto t0 = Clock::now();
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, buf.grey, cv::COLOR_BGR2GRAY), grey = buf.grey;
  else if (image.channels() == 4)
    cv::cvtColor(image, buf.grey, cv::COLOR_BGRA2GRAY), grey = buf.grey;
  else
    grey = image;
  // Blank test on the raw image: after undistortion the black border of the
  // remap would add contrast that is not in the scene.
  double lo = 0, hi = 0;
  cv::minMaxLoc(grey, &lo, &hi);
  if (hi - lo < params_.min_contrast) {
    char why[96];
    std::snprintf(why, sizeof why, "image is blank: grey levels span %g (< min_contrast %g)", hi - lo,
                  params_.min_contrast);
    EdgeResult f = failed(why);
    f.total_ms = ms_since(t_start);
    return f;
  }
  // Colour edges see a grey tube against a blue sky of the same brightness.
  cv::Mat colour;
  if (params_.colour && image.channels() >= 3) {
    if (image.channels() == 4) cv::cvtColor(image, buf.colour, cv::COLOR_BGRA2BGR), colour = buf.colour;
    else colour = image;
  }
  const cv::Rect whole(0, 0, image.cols, image.rows);
  roi = roi.empty() ? whole : (roi & whole);
  const bool part = roi != whole;
  // A part is blurred from a buffer of its own with the kernel's reach
  // around it: OpenCV's 8-bit blur rounds differently on a view at an odd
  // offset, and a grey level moves Canny's decisions (2 % of the sample's
  // edge pixels). From its own buffer the part is the whole image's, bit for bit.
  // Kernel cut at 2 sigma (5 taps for sigma 1): against sensor noise that
  // is enough, and twice as fast as OpenCV's default 3-sigma kernel.
  const int blur_half = params_.blur_sigma > 0 ? static_cast<int>(std::ceil(2 * params_.blur_sigma)) : 0;
  const int pad = params_.blur_sigma > 0 ? blur_half + 1 : 0;
  const cv::Rect wide = part ? cv::Rect(roi.x - pad, roi.y - pad, roi.width + 2 * pad, roi.height + 2 * pad) & whole : whole;
  const cv::Rect inner(roi.x - wide.x, roi.y - wide.y, roi.width, roi.height);  // the roi within `wide`
  r.grey = reusable(buf.out_grey, grey.size(), CV_8U);
  if (!map1_.empty()) {
    cv::remap(grey, r.grey, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    if (!colour.empty()) {
      // Only the part the edges need (the maps give each output pixel's source).
      cv::remap(colour, buf.undistorted, map1_(wide), map2_(wide), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      colour = buf.undistorted;
    }
  } else {
    grey.copyTo(r.grey);  // the caller's buffer may be reused for the next frame
    if (!colour.empty() && part) colour(wide).copyTo(buf.undistorted), colour = buf.undistorted;
  }
  r.undistort_ms = ms_since(t0);

  t0 = Clock::now();
  // The wide part (or the whole image), in a buffer of its own.
  cv::Mat source = colour;
  if (source.empty() && part) r.grey(wide).copyTo(buf.undistorted), source = buf.undistorted;
  else if (source.empty()) source = r.grey;
  // (The thread's buffers are only ever written by the calls that fill them,
  // never made to refer to the caller's images.)
  // The blur is one call: OpenCV's 8-bit Gaussian rounds differently when
  // called on bands of rows (a grey level here and there), and a grey level
  // moves Canny's decisions. The gradient then runs in bands of rows on every
  // core: a band is a view into the whole image, so Sobel reads the rows
  // beyond it as one call on the whole does (OpenCV's borders replicate only
  // at the edges of the underlying image), and its integer sums are the
  // whole call's, bit for bit.
  cv::Mat smooth;  // from here on, images are the roi's size
  if (params_.blur_sigma > 0) {
    const int k = 2 * blur_half + 1;
    cv::GaussianBlur(source, buf.smooth, cv::Size(k, k), params_.blur_sigma, params_.blur_sigma, cv::BORDER_REPLICATE);
    smooth = buf.smooth(inner);
  } else {
    smooth = source(inner);
  }
  // The gradient (also the edges' directions): the 3x3 Sobel of grey, or
  // of the strongest channel at each pixel.
  cv::Mat &dx = buf.dx, &dy = buf.dy;
  dx.create(smooth.size(), CV_16SC1);
  dy.create(smooth.size(), CV_16SC1);
  const bool three = smooth.channels() != 1;
  if (three) {
    buf.dx3.create(smooth.size(), CV_16SC3);
    buf.dy3.create(smooth.size(), CV_16SC3);
  }
  cv::parallel_for_(cv::Range(0, row_bands(smooth.rows)), [&](const cv::Range& bands) {
    for (int b = bands.start; b < bands.end; ++b) {
      const cv::Range rows = band(b, smooth.rows);
      const cv::Mat in = smooth.rowRange(rows);
      cv::Mat gx = (three ? buf.dx3 : dx).rowRange(rows), gy = (three ? buf.dy3 : dy).rowRange(rows);
      cv::Sobel(in, gx, CV_16S, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
      cv::Sobel(in, gy, CV_16S, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
      if (!three) continue;
      // Per pixel, the gradient of the channel where it is strongest (scaled
      // to grey levels: the channels' weights in a grey image sum to one, so a
      // channel's step counts like the same step in grey); ties go to the first.
      for (int y = rows.start; y < rows.end; ++y) {
        const short* ax = buf.dx3.ptr<short>(y);
        const short* ay = buf.dy3.ptr<short>(y);
        short* ox = dx.ptr<short>(y);
        short* oy = dy.ptr<short>(y);
        for (int x = 0; x < smooth.cols; ++x, ax += 3, ay += 3) {
          const int m0 = ax[0] * ax[0] + ay[0] * ay[0], m1 = ax[1] * ax[1] + ay[1] * ay[1],
                    m2 = ax[2] * ax[2] + ay[2] * ay[2];
          short bx = ax[0], by = ay[0];
          int bm = m0;
          if (m1 > bm) bm = m1, bx = ax[1], by = ay[1];
          if (m2 > bm) bx = ax[2], by = ay[2];
          ox[x] = bx;
          oy[x] = by;
        }
      }
    }
  });
  // L2 gradient magnitude: the thresholds do not depend on the edge's direction.
  cv::Mat& canny = buf.canny;
  cv::Canny(dx, dy, canny, params_.canny_low, params_.canny_high, true);
  r.edges_ms = ms_since(t0);

  // Grouping: Canny output is one pixel thin, so an 8-connected group's
  // pixel count is its length along the chain (junctions join chains into
  // one group, which is what we want: a contour with a branch is not clutter).
  t0 = Clock::now();
  r.edges = reusable(buf.out_edges, whole.size(), CV_8U);
  if (part) fill_outside(r.edges, roi, cv::Scalar(0));
  cv::Mat edges_in = r.edges(roi);
  group_edges(canny, params_.min_segment_px, edges_in, r.edge_pixels, r.segments, r.dropped_segments);
  r.group_ms = ms_since(t0);

  // Exact Euclidean distance; with each pixel's nearest edge tangent when the
  // directions are asked for.
  const float max_d = static_cast<float>(params_.max_distance_px);
  const cv::Mat* tangents = nullptr;
  if (params_.directions) {
    t0 = Clock::now();
    tangents = &edge_tangents(edges_in, dx, dy);
    r.directions_ms = ms_since(t0);
  }
  t0 = Clock::now();
  r.distance = reusable(buf.out_distance, whole.size(), CV_32F);
  if (part) fill_outside(r.distance, roi, cv::Scalar(max_d));
  cv::Mat distance_in = r.distance(roi);
  cv::Mat direction_in;
  if (params_.directions) {
    r.direction = reusable(buf.out_direction, whole.size(), CV_32FC2);
    if (part) fill_outside(r.direction, roi, cv::Scalar(0.f, 0.f));
    direction_in = r.direction(roi);
  }
  detail::edge_distance_transform(edges_in, max_d, tangents, distance_in, tangents ? &direction_in : nullptr);
  r.distance_ms = ms_since(t0);

  r.ok = true;
  if (r.edge_pixels == 0) r.problem = "no edges kept";  // still ok: an empty scene is a valid frame
  r.total_ms = ms_since(t_start);
  return r;
}

}  // namespace linktrack
