// track_example: the C++ API onboard, in one file. Opens a sequence in the
// shared format, builds a linktrack::Tracker, steps through its frames and
// prints each frame's latency and link states, then the median latency.
//
//   track_example SEQ_DIR [--device NAME] [--frames N] [--config FILE] [--quiet]
//
//   --device NAME   Vulkan device (or part of its name), or "cpu" for the C++
//                   reference; default: the default Vulkan device (lavapipe
//                   when there is no GPU)
//   --frames N      the first N frames only
//   --config FILE   tracker configuration (JSON; missing keys keep their defaults)
//   --quiet         no per-frame lines
//
// From another CMake project (see tests/consumer/CMakeLists.txt):
//   find_package(linktrack REQUIRED)
//   target_link_libraries(my_app PRIVATE linktrack::core)
//
// Without a Sequence (a live camera onboard), the same loop needs only the
// arm, the calibration, the start posture and, per frame, the image and the
// camera's pose from the vehicle's state estimate:
//
//   linktrack::Arm arm = linktrack::Arm::from_json("arm/arm.json");
//   linktrack::Camera camera = linktrack::Camera::from_file("calibration.yaml");
//   linktrack::Tracker tracker(arm, camera, linktrack::TrackerConfig{});
//   tracker.reset(T_world_link_at_start, /*frame=*/0, /*fps=*/30.0);  // one Pose per link
//   for (;;) {
//     cv::Mat bgr = grab();                        // camera's size, BGR or grey
//     linktrack::Pose T_world_camera = camera_pose_now();
//     linktrack::TrackStep s = tracker.step(bgr, T_world_camera);
//     // s.poses[l]: T_world_link; s.states[l]: Tracked / Filled / Lost;
//     // s.frame_ok false: the image was unusable and s.problem says why.
//   }
//
// Errors are exceptions (linktrack::Error and its kinds FileError,
// FormatError, DeviceError) whose message names the file or field.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "linktrack/error.h"
#include "linktrack/sequence.h"
#include "linktrack/tracker.h"

namespace {

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s SEQ_DIR [--device NAME] [--frames N] [--config FILE] [--quiet]\n", argv0);
  return 2;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

char state_letter(linktrack::LinkState s) {
  switch (s) {
    case linktrack::LinkState::Tracked: return 'T';
    case linktrack::LinkState::Filled: return 'F';
    case linktrack::LinkState::Lost: return 'L';
  }
  return '?';
}

}  // namespace

int main(int argc, char** argv) {
  std::string seq_dir, device, config_path;
  int max_frames = -1;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--device" && has_value) {
      device = argv[++i];
    } else if (a == "--frames" && has_value) {
      max_frames = std::atoi(argv[++i]);
      if (max_frames <= 0) return usage(argv[0]);
    } else if (a == "--config" && has_value) {
      config_path = argv[++i];
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "-h" || a == "--help") {
      usage(argv[0]);
      return 0;
    } else if (!a.empty() && a[0] != '-' && seq_dir.empty()) {
      seq_dir = a;
    } else {
      return usage(argv[0]);
    }
  }
  if (seq_dir.empty()) return usage(argv[0]);

  try {
    const linktrack::Sequence seq = linktrack::Sequence::open(seq_dir);
    linktrack::TrackerConfig config =
        config_path.empty() ? linktrack::TrackerConfig{} : linktrack::TrackerConfig::from_file(config_path);
    if (!device.empty()) config.device = device;
    linktrack::Tracker tracker(seq.arm(), seq.camera(), config);
    tracker.reset(seq.initial_poses(), 0, seq.fps());

    const int frames = max_frames > 0 ? std::min(max_frames, seq.frames()) : seq.frames();
    std::printf("sequence %s: %d frames of %d, %d links, device %s\n", seq.dir().c_str(), frames, seq.frames(),
                seq.arm().num_links(), tracker.device_name().c_str());
    if (!quiet) {
      std::printf("frame  latency_ms  tracker_ms  states (T tracked, F filled, L lost)\n");
    }

    std::vector<double> latency_ms;
    int tracked = 0, filled = 0, lost = 0, unusable = 0;
    for (int f = 0; f < frames; ++f) {
      // The latency an onboard loop sees: reading the image plus one step.
      const auto t0 = std::chrono::steady_clock::now();
      const cv::Mat image = seq.image(f);
      const linktrack::TrackStep s = tracker.step(image, seq.camera_poses()[f]);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      latency_ms.push_back(ms);

      std::string states;
      for (const linktrack::LinkState st : s.states) {
        states += state_letter(st);
        tracked += st == linktrack::LinkState::Tracked;
        filled += st == linktrack::LinkState::Filled;
        lost += st == linktrack::LinkState::Lost;
      }
      unusable += !s.frame_ok;
      if (!quiet) {
        std::printf("%5d  %10.2f  %10.2f  %s%s%s\n", f, ms, s.timings.total_ms, states.c_str(),
                    s.recovered ? "  (recovery)" : "", s.frame_ok ? "" : ("  unusable: " + s.problem).c_str());
      }
    }

    const double link_frames = std::max(1, frames * seq.arm().num_links());
    std::printf("median latency %.2f ms per frame over %d frames (image read + step)\n", median(latency_ms), frames);
    std::printf("link-frames: %.1f%% tracked, %.1f%% filled, %.1f%% lost; %d unusable frames\n",
                100.0 * tracked / link_frames, 100.0 * filled / link_frames, 100.0 * lost / link_frames, unusable);
    return 0;
  } catch (const linktrack::Error& e) {
    std::fprintf(stderr, "track_example: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "track_example: unexpected error: %s\n", e.what());
    return 1;
  }
}
