// A sequence in the shared format (`linkseq/1`): arm, camera, images, camera
// poses T_world_camera per frame, the arm's initial link poses, optional
// ground truth; and the tracking output (one TUM file per link plus
// status.csv). The reader checks what it can at open (the first image that
// decodes has the camera's size, every frame has a camera pose) so that a bad
// sequence fails before any work is done; a missing or unreadable image of
// a frame is that frame's problem (image() throws), not the sequence's.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/pose.h"

namespace linktrack {

enum class LinkState { Tracked, Filled, Lost };
const char* to_string(LinkState s);
LinkState link_state_from_string(const std::string& s, const std::string& where);

struct StatusRow {
  int frame = 0;
  std::string link;
  LinkState state = LinkState::Tracked;
  double score = 0.0;
  int inliers = 0;
};

class Sequence {
 public:
  // `path`: the sequence folder or its sequence.json.
  static Sequence open(const std::string& path);

  const std::string& dir() const { return dir_; }
  const Arm& arm() const { return arm_; }
  const Camera& camera() const { return camera_; }
  int frames() const { return frames_; }
  double fps() const { return fps_; }
  const std::vector<Pose>& camera_poses() const { return camera_poses_; }  // T_world_camera
  const std::vector<Pose>& initial_poses() const { return initial_poses_; }  // per link, T_world_link
  bool has_ground_truth() const { return !ground_truth_.empty(); }
  // ground_truth()[link][frame], T_world_link.
  const std::vector<std::vector<Pose>>& ground_truth() const { return ground_truth_; }
  // The CSV of true joint positions (header frame,<joint>,...), "" when the sequence has none.
  const std::string& ground_truth_joints() const { return ground_truth_joints_; }
  std::string image_path(int frame) const;
  // BGR 8-bit image of the camera's size; FileError / FormatError otherwise.
  cv::Mat image(int frame) const;

 private:
  std::string dir_, image_dir_, image_ext_, ground_truth_joints_;
  Arm arm_;
  Camera camera_;
  int frames_ = 0;
  double fps_ = 30.0;
  std::vector<Pose> camera_poses_, initial_poses_;
  std::vector<std::vector<Pose>> ground_truth_;
};

// What a writer of a synthetic sequence provides.
struct SequenceData {
  const Arm* arm = nullptr;
  Camera camera;
  double fps = 30.0;
  std::vector<Pose> camera_poses;                // per frame
  std::vector<Pose> initial_poses;               // per link
  std::vector<std::vector<Pose>> ground_truth;   // per link, per frame; may be empty
  std::string image_ext = "png";
  std::string meta_json = "{}";                  // written under "meta"
};
// Writes sequence.json, arm/arm.json (mesh paths relative to it: put the
// meshes under dir/arm/ first to keep the sequence self-contained), the
// trajectories and ground truth into `dir`; images are written by the caller
// as rgb/NNNNNN.<ext>.
void write_sequence(const std::string& dir, const SequenceData& data);
std::string frame_file_name(int frame, const std::string& ext);

// Tracking output: `<link>.txt` per link (TUM, T_world_link) and status.csv.
struct TrackingOutput {
  std::vector<std::string> link_names;
  std::vector<int> frames;                       // processed frame indices
  std::vector<std::vector<Pose>> poses;          // [link][i], aligned with frames
  std::vector<StatusRow> status;                 // may be empty
};
void write_tracking_output(const std::string& dir, const TrackingOutput& out, double fps);
// Reads what write_tracking_output writes (status.csv is optional). Links
// without a file are left out of link_names; their frames count as missing.
struct TrackingResult {
  std::map<std::string, std::map<int, Pose>> poses;  // link -> frame -> pose
  std::vector<StatusRow> status;
};
// links: read only these links' files (other .txt files in the folder, such
// as a user's notes, are not trajectories); empty: every .txt file.
TrackingResult read_tracking_output(const std::string& dir, double fps, const std::vector<std::string>& links = {});

}  // namespace linktrack
