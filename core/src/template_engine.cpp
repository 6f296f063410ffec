#include "linktrack/template_engine.h"

#include <chrono>

#include "linktrack/error.h"
#include "linktrack/render.h"
#include "scoring_backend.h"

namespace linktrack {

long long ScoreResult::total_samples() const {
  long long n = 0;
  for (int s : samples) n += s;
  return n;
}

TemplateEngine::TemplateEngine(const Arm& arm, const Camera& camera, const EngineParams& params,
                               const std::string& device)
    : camera_(camera), params_(params), device_(device) {
  if (!(params.contour.spacing_px > 0)) throw FormatError("engine: spacing_px must be positive");
  if (!(params.inlier_px > 0)) throw FormatError("engine: inlier_px (L) must be positive");
  if (params.min_inliers < 0) throw FormatError("engine: min_inliers (M) must be >= 0");
  if (params.occlusion_downsample < 1 || params.occlusion_downsample > kMaxOcclusionDownsample)
    throw FormatError("engine: occlusion_downsample must be 1 to " + std::to_string(kMaxOcclusionDownsample));
  auto tables = std::make_shared<std::vector<ContourTable>>();
  for (const Link& l : arm.links()) {
    meshes_.push_back(l.mesh);
    tables->push_back(pack_contour_table(*l.mesh, params.contour.crease_deg));
  }
  tables_ = tables;
  if (device == "cpu")
    backend_ = make_cpu_backend(tables_, params.threads);
  else
    backend_ = make_vulkan_backend(tables_, device);
}

TemplateEngine::~TemplateEngine() = default;
TemplateEngine::TemplateEngine(TemplateEngine&&) noexcept = default;
TemplateEngine& TemplateEngine::operator=(TemplateEngine&&) noexcept = default;

const std::string& TemplateEngine::device_name() const { return backend_->name(); }
bool TemplateEngine::on_device() const { return backend_->on_device(); }

void TemplateEngine::check_inputs(const cv::Mat& distance, const std::vector<std::vector<Pose>>& hyps,
                                  const OcclusionImage* occ, const cv::Mat* direction) const {
  const std::string size = std::to_string(camera_.width()) + "x" + std::to_string(camera_.height());
  if (distance.type() != CV_32FC1)
    throw FormatError("engine.score: distance image must be float32 (one channel)");
  if (distance.cols != camera_.width() || distance.rows != camera_.height())
    throw FormatError("engine.score: distance image is " + std::to_string(distance.cols) + "x" +
                      std::to_string(distance.rows) + ", the camera is " + size);
  if (static_cast<int>(hyps.size()) != num_links())
    throw FormatError("engine.score: hypotheses for " + std::to_string(hyps.size()) + " links, the arm has " +
                      std::to_string(num_links()));
  if (occ) {
    if (occ->depth.type() != CV_32FC1 || occ->label.type() != CV_32SC1 || occ->depth.size() != distance.size() ||
        occ->label.size() != distance.size())
      throw FormatError("engine.score: occlusion image must be float32 depth and int32 label of size " + size);
  }
  if (direction && (direction->type() != CV_32FC2 || direction->size() != distance.size()))
    throw FormatError("engine.score: direction image must be float32 with two channels (a unit tangent) of size " +
                      size);
}

ScoreResult TemplateEngine::score(const cv::Mat& distance_in, const std::vector<std::vector<Pose>>& hyps,
                                  const OcclusionImage* occlusion, const cv::Mat* direction_in, uint64_t images_id) {
  const auto t0 = std::chrono::steady_clock::now();
  check_inputs(distance_in, hyps, occlusion, direction_in);
  const cv::Mat distance = distance_in.isContinuous() ? distance_in : distance_in.clone();
  cv::Mat direction;
  if (direction_in) direction = direction_in->isContinuous() ? *direction_in : direction_in->clone();
  OcclusionImage occ;
  if (occlusion) {
    occ.depth = occlusion->depth.isContinuous() ? occlusion->depth : occlusion->depth.clone();
    occ.label = occlusion->label.isContinuous() ? occlusion->label : occlusion->label.clone();
  }
  std::vector<std::vector<PoseF>> hf(hyps.size());
  int max_n = 0;
  for (size_t l = 0; l < hyps.size(); ++l) {
    for (const Pose& T : hyps[l]) hf[l].push_back(pose_to_float(T));
    max_n = std::max(max_n, static_cast<int>(hyps[l].size()));
  }
  ScoringInput in;
  in.distance = &distance;
  in.hypotheses = &hf;
  in.occlusion = occlusion ? &occ : nullptr;
  in.camera = pinhole_of(camera_);
  in.spacing_px = static_cast<float>(params_.contour.spacing_px);
  in.near_m = static_cast<float>(params_.contour.near_m);
  in.inlier_px = static_cast<float>(params_.inlier_px);
  in.occlusion_margin_m = static_cast<float>(params_.occlusion_margin_m);
  if (direction_in) {
    in.direction = &direction;
    in.orientation_cos2 = orientation_cos2(params_.orientation_deg);
  }
  in.min_inliers = params_.min_inliers;
  in.max_hypotheses = max_n;
  in.images_id = images_id;

  ScoreResult r;
  r.num_links = num_links();
  r.num_hypotheses = max_n;
  const size_t n = static_cast<size_t>(r.num_links) * max_n;
  r.samples.assign(n, 0);
  r.inliers.assign(n, 0);
  r.mean_distance.assign(n, in.inlier_px);
  r.score.assign(n, in.inlier_px);
  if (max_n > 0) backend_->score(in, r);
  else r.best.assign(r.num_links, -1);
  r.timings.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

OcclusionImage TemplateEngine::render_occlusion(const std::vector<Pose>& T_cam_link) {
  if (static_cast<int>(T_cam_link.size()) != num_links())
    throw FormatError("engine.render_occlusion: " + std::to_string(T_cam_link.size()) + " poses, the arm has " +
                      std::to_string(num_links()) + " links");
  // On a GPU the image is rendered there; on a CPU Vulkan device (lavapipe)
  // the C++ renderer does the same work in about half the time.
  const int k = params_.occlusion_downsample;
  if (!renderer_) {
    // The same pinhole at 1/k: pixel centres map as (x + 0.5) / k - 0.5.
    Eigen::Matrix3d K = camera_.K() / k;
    K(2, 2) = 1.0;
    K(0, 2) = (camera_.cx() + 0.5) / k - 0.5;
    K(1, 2) = (camera_.cy() + 0.5) / k - 0.5;
    const Camera small(K, {}, (camera_.width() + k - 1) / k, (camera_.height() + k - 1) / k, "engine occlusion");
    renderer_ = std::make_unique<Renderer>(small, meshes_, backend_->device_type() == "cpu" ? "cpu" : device_, 1);
  }
  RenderOutput r = renderer_->render_depth_labels(T_cam_link);
  if (k == 1) return {r.depth, r.label};
  // Nearest enlargement: full-size pixel x reads small pixel floor(x / k).
  OcclusionImage out{cv::Mat(camera_.height(), camera_.width(), CV_32F),
                     cv::Mat(camera_.height(), camera_.width(), CV_32S)};
  for (int y = 0; y < camera_.height(); ++y) {
    const float* dz = r.depth.ptr<float>(y / k);
    const int* lb = r.label.ptr<int>(y / k);
    float* oz = out.depth.ptr<float>(y);
    int* ol = out.label.ptr<int>(y);
    for (int x = 0; x < camera_.width(); ++x) oz[x] = dz[x / k], ol[x] = lb[x / k];
  }
  return out;
}

std::vector<ContourSample> TemplateEngine::make_template(int link, const Pose& T_cam_link) const {
  if (link < 0 || link >= num_links()) throw FormatError("engine: no link " + std::to_string(link));
  return linktrack::make_template((*tables_)[link], T_cam_link, camera_, params_.contour);
}

std::vector<std::vector<std::vector<ContourSample>>> TemplateEngine::templates(
    const std::vector<std::vector<Pose>>& hyps) const {
  if (static_cast<int>(hyps.size()) != num_links())
    throw FormatError("engine.templates: hypotheses for " + std::to_string(hyps.size()) + " links, the arm has " +
                      std::to_string(num_links()));
  std::vector<std::vector<std::vector<ContourSample>>> out(hyps.size());
  for (size_t l = 0; l < hyps.size(); ++l)
    for (const Pose& T : hyps[l]) out[l].push_back(make_template(static_cast<int>(l), T));
  return out;
}

}  // namespace linktrack
