// Image edges (method step 11): the frame the templates are matched against.
// One call per frame turns the camera image into
//   grey      the undistorted 8-bit grey image (the camera's distortion is
//             removed with remap maps computed once, so templates project
//             with the plain pinhole K: pinhole() is the camera they obey);
//   edges     Canny edges grouped into 8-connected chains, chains shorter
//             than min_segment_px pixels dropped as clutter (texture specks,
//             noise). Grouping by connectivity rather than line fitting:
//             the links' contours are curved as often as straight, and
//             a line segment detector cost several times as much;
//   distance  the distance transform of the kept edges (pixels, exact
//             Euclidean), clamped at max_distance_px: what the template
//             engine scores against;
//   direction the unit tangent of the nearest kept edge at every pixel
//             within max_distance_px of one ((0, 0) beyond), so the engine
//             can require a sample's contour to run along the edge it lands
//             near (oriented chamfer: over texture, most pixels are near
//             some edge, few near one of the right direction).
//
// Every stage after this one reads the distance truncated at its inlier_px
// (the engine's counts, the truncated chamfer, the chain fit's and the
// refinement's bilinear reads), and the direction only where the distance is
// within it: with max_distance_px at least exact_reach_px(the largest
// inlier_px), their results are those of an unclamped transform, and the
// transform has less to do the smaller max_distance_px is.
//
//   EdgeExtractor edges(sequence.camera());
//   EdgeResult r = edges.process(sequence.image(t));  // BGR or grey
//   if (r.ok) engine.score(r.distance, hypotheses);
//
// Image content never throws: an empty, black, near-constant, non-8-bit or
// wrongly sized image gives ok = false with a `problem` text, and a distance
// image that holds max_distance_px everywhere (no template can win on it),
// so a tracker can mark the frame and go on. Bad parameters are FormatError.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "linktrack/camera.h"

namespace linktrack {

struct EdgeParams {
  double blur_sigma = 1.0;   // Gaussian pre-blur, pixels (0 = none)
  // Canny hysteresis thresholds on the L2 magnitude of the 3x3 Sobel
  // gradient of the 8-bit grey image (grey levels per pixel, times 4 for
  // the Sobel weights): a strong edge starts above canny_high, continues
  // while above canny_low.
  double canny_low = 30, canny_high = 90;
  int min_segment_px = 15;   // 8-connected edge chains with fewer pixels are dropped
  double max_distance_px = 50;  // the distance image is clamped here (see exact_reach_px)
  // An image whose grey levels span less than this is treated as blank
  // (lens cap, dropped frame): ok = false.
  double min_contrast = 5;
  // Colour images: Canny on the strongest channel's gradient at each pixel
  // rather than on grey (edges between colours of equal brightness).
  bool colour = true;
  bool directions = false;  // compute `direction` (costs time: only when a test needs it)
};

struct EdgeResult {
  cv::Mat grey;        // CV_8U undistorted grey image (camera size; zeros when the input was unusable)
  cv::Mat edges;       // CV_8U, 255 on kept edge pixels
  cv::Mat distance;    // CV_32F distance (pixels) to the nearest kept edge pixel, camera size
  cv::Mat direction;   // CV_32FC2 unit tangent of the nearest kept edge pixel ((0, 0): none within max_distance_px); empty when off
  bool ok = false;     // false: empty, blank, wrong size or type (then distance is all max_distance_px)
  std::string problem; // why not ok
  int edge_pixels = 0;      // kept edge pixels
  int segments = 0;         // kept chains
  int dropped_segments = 0; // chains dropped as shorter than min_segment_px
  // edges: blur, gradient and Canny; directions: the edge pixels' tangents
  // (0 when off); distance: the transform (carrying the tangents when on).
  double undistort_ms = 0, edges_ms = 0, group_ms = 0, directions_ms = 0, distance_ms = 0, total_ms = 0;
};

// The least max_distance_px that leaves every read truncated at
// truncation_px as exact as without a clamp. Pixel reads need truncation_px
// itself; a bilinear read below truncation_px has a corner below it, and the
// exact transform changes by at most sqrt(2) between neighbours, so its four
// corners lie below truncation_px + sqrt(2): a clamp beyond that touches no
// read that counts (and one that does count stays at or above truncation_px).
// The margin is a whole pixel more than sqrt(2), against rounding.
inline double exact_reach_px(double truncation_px) { return truncation_px + 2.0; }

class EdgeExtractor {
 public:
  // FormatError naming the field on a bad parameter (negative sigma,
  // canny_low > canny_high, non-positive max_distance_px, ...).
  EdgeExtractor(const Camera& camera, const EdgeParams& params = {});

  // The camera the outputs obey: the input camera without distortion.
  const Camera& pinhole() const { return pinhole_; }
  const Camera& camera() const { return camera_; }
  const EdgeParams& params() const { return params_; }

  // bgr_or_grey: CV_8UC3 (BGR), CV_8UC4 (BGRA) or CV_8UC1 of the camera's size.
  // roi: where to look for edges (clipped to the image; empty: everywhere).
  // Outside it there are none: edges 0, distance max_distance_px, direction
  // (0, 0); inside, edges beyond it do not count. grey is always whole.
  EdgeResult process(const cv::Mat& bgr_or_grey, cv::Rect roi = cv::Rect()) const;

 private:
  EdgeResult failed(std::string problem) const;

  Camera camera_, pinhole_;
  EdgeParams params_;
  cv::Mat map1_, map2_;  // undistortion maps; empty when the camera has no distortion
};

}  // namespace linktrack
