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

// Groups the 8-connected pixels of a binary edge map and keeps the groups
// of at least min_pixels pixels (255 in `kept`). A flood fill from each
// unvisited edge pixel: it touches only edge pixels and their neighbours,
// so it costs little on the ~10 % of pixels Canny marks (0.6 ms on the
// sample frame, where cv::connectedComponentsWithStats took 1.5 ms and
// cv::findContours 1.1-1.5 ms).
void group_edges(const cv::Mat& edges, int min_pixels, cv::Mat& kept, int& pixels, int& groups, int& dropped) {
  const int W = edges.cols, H = edges.rows, PW = W + 2;
  // Padded copy: 1 = unvisited edge pixel, 0 = background or visited; the
  // one-pixel frame of zeros removes the bounds checks from the walk.
  std::vector<uint8_t> todo(static_cast<size_t>(PW) * (H + 2), 0);
  for (int y = 0; y < H; ++y) {
    const uint8_t* e = edges.ptr<uint8_t>(y);
    uint8_t* t = &todo[static_cast<size_t>(y + 1) * PW + 1];
    for (int x = 0; x < W; ++x) t[x] = e[x] != 0;
  }
  const int offsets[8] = {-PW - 1, -PW, -PW + 1, -1, 1, PW - 1, PW, PW + 1};
  kept.create(H, W, CV_8U);
  kept.setTo(0);
  pixels = groups = dropped = 0;
  std::vector<int> stack, members;
  for (int y = 0; y < H; ++y) {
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
      if (static_cast<int>(members.size()) < min_pixels) {
        ++dropped;
        continue;
      }
      ++groups;
      pixels += static_cast<int>(members.size());
      for (int q : members) kept.at<uint8_t>(q / PW - 1, q % PW - 1) = 255;
    }
  }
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
// there; (0, 0) elsewhere. The buffer is kept between calls (fresh pages cost).
const cv::Mat& edge_tangents(const cv::Mat& edges, const cv::Mat& dx, const cv::Mat& dy) {
  thread_local cv::Mat t;
  t.create(edges.size(), CV_32FC2);
  t.setTo(cv::Scalar(0.f, 0.f));
  for (int y = 0; y < edges.rows; ++y) {
    const uchar* e = edges.ptr<uchar>(y);
    const short* gx = dx.ptr<short>(y);
    const short* gy = dy.ptr<short>(y);
    cv::Vec2f* o = t.ptr<cv::Vec2f>(y);
    for (int x = 0; x < edges.cols; ++x) {
      if (!e[x]) continue;
      const float len = std::hypot(static_cast<float>(gx[x]), static_cast<float>(gy[x]));
      if (len > 0.f) o[x] = cv::Vec2f(-gy[x] / len, gx[x] / len);
    }
  }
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
  if (smooth.channels() == 1) {
    cv::Sobel(smooth, dx, CV_16S, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
    cv::Sobel(smooth, dy, CV_16S, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
  } else {
    // Per pixel, the gradient of the channel where it is strongest (scaled
    // to grey levels: the channels' weights in a grey image sum to one, so a
    // channel's step counts like the same step in grey).
    cv::Mat &dx3 = buf.dx3, &dy3 = buf.dy3;
    cv::Sobel(smooth, dx3, CV_16S, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
    cv::Sobel(smooth, dy3, CV_16S, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
    dx.create(smooth.size(), CV_16SC1);
    dy.create(smooth.size(), CV_16SC1);
    cv::parallel_for_(cv::Range(0, smooth.rows), [&](const cv::Range& rows) {
      for (int y = rows.start; y < rows.end; ++y) {
        const cv::Vec3s* ax = dx3.ptr<cv::Vec3s>(y);
        const cv::Vec3s* ay = dy3.ptr<cv::Vec3s>(y);
        short* ox = dx.ptr<short>(y);
        short* oy = dy.ptr<short>(y);
        for (int x = 0; x < smooth.cols; ++x) {
          int best = 0, best_m = -1;
          for (int c = 0; c < 3; ++c) {
            const int m = ax[x][c] * ax[x][c] + ay[x][c] * ay[x][c];
            if (m > best_m) best_m = m, best = c;
          }
          ox[x] = ax[x][best];
          oy[x] = ay[x][best];
        }
      }
    });
  }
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
  t0 = Clock::now();
  const float max_d = static_cast<float>(params_.max_distance_px);
  r.distance = reusable(buf.out_distance, whole.size(), CV_32F);
  if (part) fill_outside(r.distance, roi, cv::Scalar(max_d));
  cv::Mat distance_in = r.distance(roi);
  if (params_.directions) {
    r.direction = reusable(buf.out_direction, whole.size(), CV_32FC2);
    if (part) fill_outside(r.direction, roi, cv::Scalar(0.f, 0.f));
    cv::Mat direction_in = r.direction(roi);
    detail::edge_distance_transform(edges_in, max_d, &edge_tangents(edges_in, dx, dy), distance_in, &direction_in);
  } else {
    detail::edge_distance_transform(edges_in, max_d, nullptr, distance_in, nullptr);
  }
  r.distance_ms = ms_since(t0);

  r.ok = true;
  if (r.edge_pixels == 0) r.problem = "no edges kept";  // still ok: an empty scene is a valid frame
  r.total_ms = ms_since(t_start);
  return r;
}

}  // namespace linktrack
