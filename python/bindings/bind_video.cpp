// Video input and output, and overlay drawing, for the command line: thin
// wrappers over OpenCV (videoio, imgproc). Python images are RGB.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common.h"

namespace linktrack::py_bind {

namespace {

cv::Mat rgb_to_bgr(const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& a, const char* what) {
  if (a.ndim() != 3 || a.shape(2) != 3)
    throw FormatError(std::string(what) + ": expected an (H, W, 3) uint8 RGB image, got shape " + shape_of(a));
  cv::Mat rgb(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC3, const_cast<uint8_t*>(a.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

py::array_t<uint8_t> bgr_to_rgb(const cv::Mat& bgr_in) {
  cv::Mat bgr = bgr_in.channels() == 1 ? cv::Mat() : bgr_in;
  if (bgr_in.channels() == 1) cv::cvtColor(bgr_in, bgr, cv::COLOR_GRAY2BGR);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  py::array_t<uint8_t> out({rgb.rows, rgb.cols, 3});
  for (int r = 0; r < rgb.rows; ++r) std::memcpy(out.mutable_data(r, 0, 0), rgb.ptr(r), static_cast<size_t>(rgb.cols) * 3);
  return out;
}

class VideoReader {
 public:
  explicit VideoReader(const py::object& source) {
    if (py::isinstance<py::int_>(source)) {
      name_ = "camera " + std::to_string(source.cast<int>());
      cap_.open(source.cast<int>());
    } else {
      name_ = source.cast<std::string>();
      cap_.open(name_);
    }
    if (!cap_.isOpened()) throw FileError(name_ + ": cannot open the video or camera");
  }
  py::object read() {
    cv::Mat frame;
    {
      py::gil_scoped_release release;
      if (!cap_.read(frame) || frame.empty()) return py::none();
    }
    return bgr_to_rgb(frame);
  }
  double fps() const { return cap_.get(cv::CAP_PROP_FPS); }
  int frames() const { return static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_COUNT)); }

 private:
  std::string name_;
  cv::VideoCapture cap_;
};

class VideoWriter {
 public:
  VideoWriter(const std::string& path, double fps, int width, int height) : path_(path) {
    const auto dot = path.find_last_of('.');
    const std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
    const int fourcc = ext == "mp4" ? cv::VideoWriter::fourcc('m', 'p', '4', 'v') : cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
    if (!writer_.open(path, fourcc, fps, cv::Size(width, height)))
      throw FileError(path + ": cannot write video (use .avi or .mp4)");
  }
  void write(const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& rgb) {
    cv::Mat bgr = rgb_to_bgr(rgb, "VideoWriter.write");
    py::gil_scoped_release release;
    writer_.write(bgr);
  }
  void close() { writer_.release(); }

 private:
  std::string path_;
  cv::VideoWriter writer_;
};

cv::Scalar state_colour(const std::string& s) {
  if (s == "tracked") return {80, 200, 60};   // BGR green
  if (s == "filled") return {0, 165, 255};    // orange
  return {40, 40, 230};                       // red: lost
}

}  // namespace

void bind_video(py::module_& m) {
  py::class_<VideoReader>(m, "VideoReader", "Frames of a video file or camera index (OpenCV), as (H, W, 3) RGB.")
      .def(py::init<py::object>(), py::arg("source"))
      .def("read", &VideoReader::read, "The next frame, or None at the end.")
      .def_property_readonly("fps", &VideoReader::fps)
      .def_property_readonly("frames", &VideoReader::frames);
  py::class_<VideoWriter>(m, "VideoWriter", "An .avi (MJPG) or .mp4 (mp4v) video, frames given as (H, W, 3) RGB.")
      .def(py::init<const std::string&, double, int, int>(), py::arg("path"), py::arg("fps"), py::arg("width"),
           py::arg("height"))
      .def("write", &VideoWriter::write, py::arg("rgb"))
      .def("close", &VideoWriter::close);

  m.def("write_image", [](const std::string& path, const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& rgb) {
    cv::Mat bgr = rgb_to_bgr(rgb, "write_image");
    if (!cv::imwrite(path, bgr)) throw FileError(path + ": cannot write image");
  }, py::arg("path"), py::arg("rgb"));

  m.def("draw_overlay", [](const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& rgb,
                           const py::list& contours, const std::vector<std::string>& states,
                           const std::vector<std::string>& labels, const std::string& caption) {
    cv::Mat bgr = rgb_to_bgr(rgb, "draw_overlay");
    if (contours.size() != states.size())
      throw FormatError("draw_overlay: " + std::to_string(contours.size()) + " contours but " +
                        std::to_string(states.size()) + " states");
    for (size_t l = 0; l < contours.size(); ++l) {
      auto pts = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(contours[l]);
      if (!pts || pts.ndim() != 2 || pts.shape(1) != 2) throw FormatError("draw_overlay: contours must be (k, 2) arrays");
      const cv::Scalar c = state_colour(states[l]);
      auto v = pts.unchecked<2>();
      cv::Point2f centre(0, 0);
      int inside = 0;
      for (py::ssize_t i = 0; i < pts.shape(0); ++i) {
        const cv::Point2f p(v(i, 0), v(i, 1));
        cv::circle(bgr, cv::Point(cvRound(p.x * 4), cvRound(p.y * 4)), 4, c, cv::FILLED, cv::LINE_AA, 2);
        if (p.x >= 0 && p.y >= 0 && p.x < bgr.cols && p.y < bgr.rows) centre += p, ++inside;
      }
      if (inside && l < labels.size()) {
        centre /= static_cast<float>(inside);
        cv::putText(bgr, labels[l], centre + cv::Point2f(12, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, c, 1, cv::LINE_AA);
      }
    }
    int y = 16;
    for (const auto& [s, name] : std::vector<std::pair<std::string, std::string>>{{"tracked", "tracked"}, {"filled", "filled"}, {"lost", "lost"}}) {
      cv::rectangle(bgr, cv::Rect(bgr.cols - 90, y - 9, 10, 10), state_colour(s), cv::FILLED);
      cv::putText(bgr, name, cv::Point(bgr.cols - 75, y), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
      y += 16;
    }
    if (!caption.empty())
      cv::putText(bgr, caption, cv::Point(8, bgr.rows - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    return bgr_to_rgb(bgr);
  }, py::arg("image"), py::arg("contours"), py::arg("states"), py::arg("labels") = std::vector<std::string>{},
     py::arg("caption") = "", "The image with each link's contour points drawn in its state's colour.");
}

}  // namespace linktrack::py_bind
