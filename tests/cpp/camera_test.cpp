// Camera models and calibration files.
#include "linktrack/camera.h"

#include <opencv2/calib3d.hpp>

#include "linktrack/error.h"
#include "test_util.h"

namespace linktrack {
namespace {

Eigen::Matrix3d K600() {
  Eigen::Matrix3d K;
  K << 600, 0, 319.5, 0, 610, 239.5, 0, 0, 1;
  return K;
}

TEST(Camera, PinholeProjection) {
  Camera c(K600(), {}, 640, 480);
  Eigen::Vector2d px = c.project(Eigen::Vector3d(0.1, -0.05, 2.0));
  EXPECT_NEAR(px.x(), 319.5 + 600 * 0.05, 1e-9);
  EXPECT_NEAR(px.y(), 239.5 - 610 * 0.025, 1e-9);
  EXPECT_TRUE(std::isnan(c.project(Eigen::Vector3d(0, 0, -1)).x()));
}

TEST(Camera, DistortionMatchesOpenCVAndUndistortInverts) {
  std::vector<double> d = {-0.2, 0.05, 0.001, -0.002, 0.01};
  Camera c(K600(), d, 640, 480);
  cv::Mat K(3, 3, CV_64F), D(1, 5, CV_64F, d.data());
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) K.at<double>(r, k) = K600()(r, k);
  std::vector<cv::Point3d> pts = {{0.3, 0.2, 1.0}, {-0.4, 0.1, 1.5}};
  std::vector<cv::Point2d> ref;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, ref);
  for (size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d px = c.project({pts[i].x, pts[i].y, pts[i].z});
    EXPECT_NEAR(px.x(), ref[i].x, 1e-6);
    EXPECT_NEAR(px.y(), ref[i].y, 1e-6);
    Eigen::Vector2d u = c.undistort_pixel(px);
    Eigen::Vector2d ideal = c.project_pinhole({pts[i].x, pts[i].y, pts[i].z});
    EXPECT_NEAR((u - ideal).norm(), 0.0, 1e-3);
  }
}

TEST(Camera, LoadsSequenceJsonOpenCVAndRos) {
  test::TempDir t;
  test::write_text(t.path("sequence.json"), R"({"format": "linkseq/1", "camera": {"width": 640, "height": 480,
    "K": [[600, 0, 319.5], [0, 610, 239.5], [0, 0, 1]], "dist": [0.1, 0, 0, 0, 0]}})");
  test::write_text(t.path("cv.yaml"), R"(%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 600., 0., 319.5, 0., 610., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.1, 0., 0., 0., 0. ]
)");
  test::write_text(t.path("cv.xml"), R"(<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width><image_height>480</image_height>
<camera_matrix type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
<data>600. 0. 319.5 0. 610. 239.5 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix"><rows>5</rows><cols>1</cols><dt>d</dt>
<data>0.1 0. 0. 0. 0.</data></distortion_coefficients>
</opencv_storage>
)");
  test::write_text(t.path("ros.yaml"), R"(image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [600.0, 0.0, 319.5, 0.0, 610.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
)");
  for (const char* f : {"sequence.json", "cv.yaml", "cv.xml", "ros.yaml"}) {
    SCOPED_TRACE(f);
    Camera c = Camera::from_file(t.path(f));
    EXPECT_EQ(c.width(), 640);
    EXPECT_EQ(c.height(), 480);
    EXPECT_TRUE(c.K().isApprox(K600()));
    ASSERT_EQ(c.dist().size(), 5u);
    EXPECT_DOUBLE_EQ(c.dist()[0], 0.1);
  }
}

TEST(CameraBadInput, Errors) {
  test::TempDir t;
  test::write_text(t.path("bad.json"), R"({"camera": {"width": 640, "height": 480, "K": [[600, 0], [0, 600, 2], [0, 0, 1]]}})");
  EXPECT_THROW_MSG(Camera::from_file(t.path("bad.json")), FormatError, "camera.K[0]: expected a row of 3 numbers");
  test::write_text(t.path("nosize.json"), R"({"K": [[600, 0, 1], [0, 600, 2], [0, 0, 1]]})");
  EXPECT_THROW_MSG(Camera::from_file(t.path("nosize.json")), FormatError, "missing key 'width'");
  EXPECT_THROW_MSG(Camera(K600(), {}, 0, 480), FormatError, "image size must be 1..32768 pixels a side, found 0x480");
  EXPECT_THROW_MSG(Camera::from_file(t.path("none.yaml")), FileError, "cannot open");
  test::write_text(t.path("nok.yaml"), "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n");
  EXPECT_THROW_MSG(Camera::from_file(t.path("nok.yaml")), FormatError, "missing key 'camera_matrix'");
}

TEST(CameraBadInput, NestingAndStructureAreCheckedBeforeOpenCV) {
  test::TempDir t;
  const std::string deep(100000, '[');
  test::write_text(t.path("deep.yaml"), "%YAML:1.0\n---\ncamera_matrix: " + deep + "\n");
  EXPECT_THROW_MSG(Camera::from_file(t.path("deep.yaml")), FormatError, "deep.yaml: line 3: YAML nested deeper than 64");
  test::write_text(t.path("dash.yaml"), "image_width: " + std::string(65536, '-') + "\n");
  EXPECT_THROW_MSG(Camera::from_file(t.path("dash.yaml")), FormatError, "dash.yaml: line 3: YAML nested deeper");
  std::string xml = "<?xml version=\"1.0\"?>\n<opencv_storage>";
  for (int i = 0; i < 100000; ++i) xml += "<a>";
  test::write_text(t.path("deep.xml"), xml);
  EXPECT_THROW_MSG(Camera::from_file(t.path("deep.xml")), FormatError, "deep.xml: line 2: XML nested deeper than 64");
  test::write_text(t.path("s.xml"), "<?xml n=\"\"?><e d=");
  EXPECT_THROW_MSG(Camera::from_file(t.path("s.xml")), FormatError, "s.xml: line 1: attribute value without quotes in <e>");
  test::write_text(t.path("deep.json"), "{\"width\": " + deep + "}");
  EXPECT_THROW_MSG(Camera::from_file(t.path("deep.json")), FormatError, "deep.json: line 1: JSON nested deeper than 64");
}

TEST(CameraBadInput, MatricesAndSizesAreStrict) {
  test::TempDir t;
  const std::string k = "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: DT\n   data: [ 500., 0., X, 0., 500., 240., 0., 0., 1. ]\n";
  auto yaml = [&](const std::string& dt, const std::string& x, const std::string& w) {
    std::string m = k;
    m.replace(m.find("DT"), 2, dt);
    m.replace(m.find("X"), 1, x);
    return "%YAML:1.0\n---\nimage_width: " + w + "\nimage_height: 480\n" + m;
  };
  test::write_text(t.path("ok.yaml"), yaml("d", "320.", "640"));
  EXPECT_EQ(Camera::from_file(t.path("ok.yaml")).cx(), 320.0);
  test::write_text(t.path("str.yaml"), yaml("d", "\"x\"", "640"));
  EXPECT_THROW_MSG(Camera::from_file(t.path("str.yaml")), FormatError,
                   "str.yaml: camera_matrix.data[2]: expected a number, found a string");
  test::write_text(t.path("u.yaml"), yaml("u", "280.7", "640"));
  EXPECT_THROW_MSG(Camera::from_file(t.path("u.yaml")), FormatError, "u.yaml: camera_matrix.data[0]: 500 does not fit dt 'u'");
  test::write_text(t.path("w.yaml"), yaml("d", "320.", "640.7"));
  EXPECT_THROW_MSG(Camera::from_file(t.path("w.yaml")), FormatError, "w.yaml: image_width: expected an integer, found 640.7");
  test::write_text(t.path("ros.yaml"), "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 7\n  cols: 1\n"
                                       "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n");
  EXPECT_THROW_MSG(Camera::from_file(t.path("ros.yaml")), FormatError,
                   "ros.yaml: camera_matrix: declared 7x1 but data holds 9 numbers");
  test::write_text(t.path("big.json"), R"({"width": 2e9, "height": 2e9, "K": [[600, 0, 1], [0, 600, 2], [0, 0, 1]]})");
  EXPECT_THROW_MSG(Camera::from_file(t.path("big.json")), FormatError, "big.json: width: 2000000000.0 is outside [1, 32768]");
}

}  // namespace
}  // namespace linktrack
