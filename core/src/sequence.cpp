#include "linktrack/sequence.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "json_util.h"
#include "linktrack/error.h"
#include "linktrack/tum.h"

namespace linktrack {

namespace fs = std::filesystem;
using detail::Json;

const char* to_string(LinkState s) {
  switch (s) {
    case LinkState::Tracked: return "tracked";
    case LinkState::Filled: return "filled";
    case LinkState::Lost: return "lost";
  }
  return "?";
}

LinkState link_state_from_string(const std::string& s, const std::string& where) {
  if (s == "tracked") return LinkState::Tracked;
  if (s == "filled") return LinkState::Filled;
  if (s == "lost") return LinkState::Lost;
  throw FormatError(where + ": state '" + s + "' is not tracked, filled or lost");
}

std::string frame_file_name(int frame, const std::string& ext) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06d.", frame);
  return buf + ext;
}

namespace {

// Every frame 0..frames-1 must have a pose.
std::vector<Pose> dense_trajectory(const std::string& path, double fps, int frames) {
  std::map<int, Pose> m = read_tum(path, fps);
  std::vector<Pose> out;
  out.reserve(frames);
  for (int i = 0; i < frames; ++i) {
    auto it = m.find(i);
    if (it == m.end())
      throw FormatError(path + ": no pose for frame " + std::to_string(i) + " (timestamp " +
                        std::to_string(i / fps) + ")");
    out.push_back(it->second);
  }
  return out;
}

}  // namespace

Sequence Sequence::open(const std::string& path_in) {
  std::string json_path = path_in;
  if (fs::is_directory(path_in)) json_path = (fs::path(path_in) / "sequence.json").string();
  if (!fs::exists(json_path)) throw FileError(json_path + ": sequence file not found");
  const Json j = detail::read_json_file(json_path);
  if (!j.is_object()) throw FormatError(json_path + ": expected a JSON object at the top level");
  const std::string format = detail::get_string(detail::require(j, "format", json_path, ""), json_path, "format");
  if (format != "linkseq/1")
    throw FormatError(json_path + ": format: expected \"linkseq/1\", found \"" + format + "\"");

  Sequence s;
  s.dir_ = detail::dirname(json_path);
  const auto file_of = [&](const char* key) {
    return detail::join_path(s.dir_, detail::get_string(detail::require(j, key, json_path, ""), json_path, key));
  };
  const std::string arm_path = file_of("arm");
  if (!fs::exists(arm_path)) throw FileError(json_path + ": arm: file not found: " + arm_path);
  s.arm_ = Arm::load(arm_path);
  s.camera_ = Camera::from_file(json_path);
  s.fps_ = detail::get_number(detail::require(j, "fps", json_path, ""), json_path, "fps");
  if (!(s.fps_ > 0)) throw FormatError(json_path + ": fps: must be positive");
  // One image file per frame: ten million is beyond any recording.
  s.frames_ = detail::get_int(detail::require(j, "frames", json_path, ""), json_path, "frames", 1, 10000000);

  s.camera_poses_ = dense_trajectory(file_of("camera_poses"), s.fps_, s.frames_);

  const std::string init_path = file_of("initial_link_poses");
  const Json init = detail::read_json_file(init_path);
  if (!init.is_object()) throw FormatError(init_path + ": expected an object of link name -> 4x4 matrix");
  for (auto it = init.begin(); it != init.end(); ++it)
    if (s.arm_.find_link(it.key()) < 0)
      throw FormatError(init_path + ": " + it.key() + ": no such link in " + arm_path);
  for (const Link& l : s.arm_.links()) {
    const Json& m = detail::require(init, l.name.c_str(), init_path, "");
    s.initial_poses_.push_back(pose_from_matrix(detail::get_mat4(m, init_path, l.name), init_path + ": " + l.name));
  }

  if (j.contains("ground_truth") && !j["ground_truth"].is_null()) {
    const std::string gt_dir = file_of("ground_truth");
    if (!fs::is_directory(gt_dir)) throw FileError(json_path + ": ground_truth: folder not found: " + gt_dir);
    for (const Link& l : s.arm_.links()) {
      const std::string p = (fs::path(gt_dir) / (l.name + ".txt")).string();
      if (!fs::exists(p)) throw FileError(p + ": ground-truth file for link '" + l.name + "' not found");
      s.ground_truth_.push_back(dense_trajectory(p, s.fps_, s.frames_));
    }
  }

  if (j.contains("ground_truth_joints") && !j["ground_truth_joints"].is_null()) {
    s.ground_truth_joints_ = file_of("ground_truth_joints");
    if (!fs::is_regular_file(s.ground_truth_joints_))
      throw FileError(json_path + ": ground_truth_joints: file not found: " + s.ground_truth_joints_);
  }

  s.image_dir_ = file_of("image_dir");
  if (!fs::is_directory(s.image_dir_)) throw FileError(json_path + ": image_dir: folder not found: " + s.image_dir_);
  if (j.contains("image_ext")) {
    s.image_ext_ = detail::get_string(j["image_ext"], json_path, "image_ext");
    if (!s.image_ext_.empty() && s.image_ext_[0] == '.') s.image_ext_ = s.image_ext_.substr(1);
  }
  // A missing or undecodable image of some frame is a bad frame (a dropped
  // frame of a recording), not a broken sequence: the tracker skips and
  // reports it. The first image found fixes the extension (when not given);
  // the first that decodes is checked against the camera's size.
  int first = -1;
  for (int i = 0; i < s.frames_ && first < 0; ++i) {
    if (!s.image_ext_.empty()) {
      if (fs::exists(s.image_path(i))) first = i;
      continue;
    }
    for (const char* e : {"png", "jpg", "jpeg"})
      if (fs::exists(fs::path(s.image_dir_) / frame_file_name(i, e))) { s.image_ext_ = e; first = i; break; }
  }
  if (first < 0)
    throw FileError(s.image_dir_ + ": no frame image (expected 000000.png or .jpg up to frame " +
                    std::to_string(s.frames_ - 1) + ")");
  for (int i = first; i < s.frames_; ++i) {
    if (cv::imread(s.image_path(i), cv::IMREAD_COLOR).empty()) continue;
    s.image(i);  // throws when the image is not of the camera's size
    return s;
  }
  throw FormatError(s.image_dir_ + ": no frame image can be decoded");
}

std::string Sequence::image_path(int frame) const {
  return (fs::path(image_dir_) / frame_file_name(frame, image_ext_)).string();
}

cv::Mat Sequence::image(int frame) const {
  if (frame < 0 || frame >= frames_)
    throw Error("frame " + std::to_string(frame) + " is outside the sequence (0.." + std::to_string(frames_ - 1) + ")");
  const std::string p = image_path(frame);
  cv::Mat im = cv::imread(p, cv::IMREAD_COLOR);
  if (im.empty()) {
    if (!fs::exists(p)) throw FileError(p + ": image not found");
    throw FormatError(p + ": image cannot be decoded");
  }
  if (im.cols != camera_.width() || im.rows != camera_.height())
    throw FormatError(p + ": image is " + std::to_string(im.cols) + "x" + std::to_string(im.rows) +
                      ", the camera in sequence.json is " + std::to_string(camera_.width()) + "x" +
                      std::to_string(camera_.height()));
  return im;
}

void write_sequence(const std::string& dir, const SequenceData& d) {
  if (!d.arm) throw Error("write_sequence: no arm");
  const Arm& arm = *d.arm;
  const int frames = static_cast<int>(d.camera_poses.size());
  fs::create_directories(fs::path(dir) / "arm");
  fs::create_directories(fs::path(dir) / "rgb");
  arm.to_json((fs::path(dir) / "arm" / "arm.json").string());

  Json cam;
  cam["width"] = d.camera.width();
  cam["height"] = d.camera.height();
  cam["K"] = Json::array();
  for (int r = 0; r < 3; ++r) cam["K"].push_back({d.camera.K()(r, 0), d.camera.K()(r, 1), d.camera.K()(r, 2)});
  cam["dist"] = d.camera.dist().empty() ? std::vector<double>(5, 0.0) : d.camera.dist();
  Json j;
  j["format"] = "linkseq/1";
  j["arm"] = "arm/arm.json";
  j["camera"] = cam;
  j["fps"] = d.fps;
  j["frames"] = frames;
  j["image_dir"] = "rgb";
  j["image_ext"] = d.image_ext;
  j["camera_poses"] = "camera_poses.txt";
  j["initial_link_poses"] = "initial_link_poses.json";
  if (!d.ground_truth.empty()) j["ground_truth"] = "gt";
  j["meta"] = Json::parse(d.meta_json);
  detail::write_json_file((fs::path(dir) / "sequence.json").string(), j);

  std::vector<int> idx(frames);
  for (int i = 0; i < frames; ++i) idx[i] = i;
  write_tum((fs::path(dir) / "camera_poses.txt").string(), idx, d.camera_poses, d.fps,
            "T_world_camera (OpenCV camera axes)");
  Json init;
  for (int l = 0; l < arm.num_links(); ++l) {
    const Eigen::Matrix4d M = d.initial_poses.at(l).matrix();
    Json m = Json::array();
    for (int r = 0; r < 4; ++r) m.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
    init[arm.links()[l].name] = m;
  }
  detail::write_json_file((fs::path(dir) / "initial_link_poses.json").string(), init);
  if (!d.ground_truth.empty()) {
    fs::create_directories(fs::path(dir) / "gt");
    for (int l = 0; l < arm.num_links(); ++l)
      write_tum((fs::path(dir) / "gt" / (arm.links()[l].name + ".txt")).string(), idx, d.ground_truth.at(l),
                d.fps, "ground truth T_world_" + arm.links()[l].name);
  }
}

void write_tracking_output(const std::string& dir, const TrackingOutput& out, double fps) {
  fs::create_directories(dir);
  for (size_t l = 0; l < out.link_names.size(); ++l)
    write_tum((fs::path(dir) / (out.link_names[l] + ".txt")).string(), out.frames, out.poses.at(l), fps,
              "linktrack estimate T_world_" + out.link_names[l]);
  if (out.status.empty()) return;
  const std::string p = (fs::path(dir) / "status.csv").string();
  std::ofstream f(p);
  if (!f) throw FileError(p + ": cannot write");
  f << "frame,link,state,score,inliers\n";
  char buf[64];
  for (const StatusRow& r : out.status) {
    std::snprintf(buf, sizeof buf, "%.4f", r.score);
    f << r.frame << "," << r.link << "," << to_string(r.state) << "," << buf << "," << r.inliers << "\n";
  }
}

TrackingResult read_tracking_output(const std::string& dir, double fps, const std::vector<std::string>& links) {
  if (!fs::is_directory(dir)) throw FileError(dir + ": tracking output folder not found");
  TrackingResult r;
  if (!links.empty()) {
    for (const std::string& name : links) {
      const fs::path p = fs::path(dir) / (name + ".txt");
      if (fs::exists(p)) r.poses[name] = read_tum(p.string(), fps);
    }
  } else {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() != ".txt") continue;
      r.poses[e.path().stem().string()] = read_tum(e.path().string(), fps);
    }
  }
  const fs::path sp = fs::path(dir) / "status.csv";
  if (fs::exists(sp)) {
    std::ifstream f(sp);
    std::string line;
    int line_no = 0;
    while (std::getline(f, line)) {
      ++line_no;
      if (line_no == 1 || line.empty()) continue;
      std::stringstream ls(line);
      std::string frame, link, state, score, inliers;
      const std::string where = sp.string() + ": line " + std::to_string(line_no);
      if (!std::getline(ls, frame, ',') || !std::getline(ls, link, ',') || !std::getline(ls, state, ',') ||
          !std::getline(ls, score, ',') || !std::getline(ls, inliers))
        throw FormatError(where + ": expected frame,link,state,score,inliers");
      StatusRow row;
      try {
        row.frame = std::stoi(frame);
        row.score = std::stod(score);
        row.inliers = std::stoi(inliers);
      } catch (const std::exception&) {
        throw FormatError(where + ": frame, score and inliers must be numbers");
      }
      row.link = link;
      row.state = link_state_from_string(state, where);
      r.status.push_back(row);
    }
  }
  return r;
}

}  // namespace linktrack
