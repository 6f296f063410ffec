// Renderer, Material and Light for Python. Images are RGB here (C++ is BGR);
// every array is shape-checked with a message that says what was expected,
// and the GIL is released while the renderer works.
#include <opencv2/imgproc.hpp>

#include <cstring>
#include <optional>

#include "common.h"
#include "linktrack/camera.h"
#include "linktrack/mesh.h"
#include "linktrack/render.h"

namespace linktrack::py_bind {

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

std::string vec_text(const Eigen::Vector3f& v) {
  return "(" + std::to_string(v.x()) + ", " + std::to_string(v.y()) + ", " + std::to_string(v.z()) + ")";
}

Eigen::Vector3f vector3(const py::handle& obj, const std::string& what) {
  FloatArray a = FloatArray::ensure(obj);
  if (!a || a.ndim() != 1 || a.shape(0) != 3)
    throw FormatError(what + ": expected shape (3,), got " + (a ? shape_of(a) : std::string("a non-numeric value")));
  return {a.at(0), a.at(1), a.at(2)};
}

std::vector<Pose> checked_poses(const Renderer& r, const py::handle& obj, const std::string& fn) {
  const std::string what = "Renderer." + fn + ": poses";
  std::vector<Pose> poses = poses_from_numpy(obj, what);
  if (static_cast<int>(poses.size()) != r.num_meshes())
    throw FormatError(what + ": expected (" + std::to_string(r.num_meshes()) + ", 4, 4), one pose per mesh, got (" +
                      std::to_string(poses.size()) + ", 4, 4)");
  return poses;
}

// (H, W, 3) uint8 RGB -> BGR cv::Mat (a copy).
cv::Mat background_bgr(const Camera& cam, const py::handle& obj) {
  const std::string want = "(" + std::to_string(cam.height()) + ", " + std::to_string(cam.width()) + ", 3)";
  if (!py::isinstance<py::array>(obj))
    throw FormatError("Renderer.render: background: expected None or a " + want + " uint8 RGB array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<uint8_t>()) || a.ndim() != 3 || a.shape(0) != cam.height() ||
      a.shape(1) != cam.width() || a.shape(2) != 3)
    throw FormatError("Renderer.render: background: expected a " + want + " uint8 RGB array, got " +
                      std::string(py::str(a.dtype())) + " " + shape_of(a));
  auto c = py::array_t<uint8_t, py::array::c_style>::ensure(a);
  cv::Mat rgb(cam.height(), cam.width(), CV_8UC3, const_cast<uint8_t*>(c.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

template <class T>
py::array_t<T> image_array(const cv::Mat& m, int channels) {
  std::vector<py::ssize_t> shape{m.rows, m.cols};
  if (channels > 1) shape.push_back(channels);
  py::array_t<T> a(shape);
  const size_t row = static_cast<size_t>(m.cols) * m.elemSize();
  for (int r = 0; r < m.rows; ++r) std::memcpy(reinterpret_cast<char*>(a.mutable_data()) + r * row, m.ptr(r), row);
  return a;
}

py::dict depth_label_dict(const RenderOutput& out) {
  py::dict d;
  d["depth"] = image_array<float>(out.depth, 1);
  d["label"] = image_array<int32_t>(out.label, 1);
  return d;
}

}  // namespace

void bind_render(py::module_& m) {
  py::class_<Material>(m, "Material", "Surface of one mesh: RGB albedo 0..1, specular weight, shininess exponent.")
      .def(py::init([](py::object albedo, float specular, float shininess) {
             Material mat;
             if (!albedo.is_none()) mat.albedo = vector3(albedo, "Material: albedo");
             mat.specular = specular;
             mat.shininess = shininess;
             return mat;
           }),
           py::arg("albedo") = py::none(), py::arg("specular") = 0.3f, py::arg("shininess") = 32.f)
      .def_readwrite("albedo", &Material::albedo)
      .def_readwrite("specular", &Material::specular)
      .def_readwrite("shininess", &Material::shininess)
      .def("__repr__", [](const Material& mat) {
        return "<linktrack.Material albedo=" + vec_text(mat.albedo) + " specular=" + std::to_string(mat.specular) +
               " shininess=" + std::to_string(mat.shininess) + ">";
      });

  py::class_<Light>(m, "Light", "One point light in the camera frame (RGB colour) plus white ambient.")
      .def(py::init([](py::object position_cam, py::object color, float ambient) {
             Light l;
             if (!position_cam.is_none()) l.position_cam = vector3(position_cam, "Light: position_cam");
             if (!color.is_none()) l.color = vector3(color, "Light: color");
             l.ambient = ambient;
             return l;
           }),
           py::arg("position_cam") = py::none(), py::arg("color") = py::none(), py::arg("ambient") = 0.25f)
      .def_readwrite("position_cam", &Light::position_cam)
      .def_readwrite("color", &Light::color)
      .def_readwrite("ambient", &Light::ambient)
      .def("__repr__", [](const Light& l) {
        return "<linktrack.Light position_cam=" + vec_text(l.position_cam) + " color=" + vec_text(l.color) +
               " ambient=" + std::to_string(l.ambient) + ">";
      });

  py::class_<Renderer>(m, "Renderer",
                       "Shaded triangle renderer (ideal pinhole: the camera's distortion is ignored). "
                       "device: None = default Vulkan device, a device name, or 'cpu' for the C++ reference.")
      .def(py::init([](const Camera& camera, std::vector<std::shared_ptr<Mesh>> meshes,
                       std::optional<std::string> device, int supersample) {
             std::vector<std::shared_ptr<const Mesh>> cm(meshes.begin(), meshes.end());
             py::gil_scoped_release release;
             return std::make_unique<Renderer>(camera, std::move(cm), device.value_or(""), supersample);
           }),
           py::arg("camera"), py::arg("meshes"), py::arg("device") = py::none(), py::arg("supersample") = 2)
      .def_property_readonly("device_name", &Renderer::device_name)
      .def_property_readonly("supersample", &Renderer::supersample)
      .def_property_readonly("num_meshes", &Renderer::num_meshes)
      .def("render",
           [](Renderer& r, py::object poses_cam, py::object albedo, py::object light_pos_cam, float ambient,
              float specular, float shininess, py::object background, py::object light_color,
              std::optional<std::vector<Material>> materials, std::optional<Light> light) {
             const std::vector<Pose> poses = checked_poses(r, poses_cam, "render");
             const size_t n = poses.size();
             std::vector<Material> mats(n);
             if (materials) {
               if (!albedo.is_none())
                 throw FormatError("Renderer.render: give either albedo or materials, not both");
               mats = *materials;
               if (mats.size() != n)
                 throw FormatError("Renderer.render: materials: expected " + std::to_string(n) +
                                   " (one per mesh), got " + std::to_string(mats.size()));
             } else {
               for (Material& mat : mats) mat.specular = specular, mat.shininess = shininess;
               if (!albedo.is_none()) {
                 FloatArray a = FloatArray::ensure(albedo);
                 if (!a || a.ndim() != 2 || a.shape(0) != static_cast<py::ssize_t>(n) || a.shape(1) != 3)
                   throw FormatError("Renderer.render: albedo: expected (" + std::to_string(n) +
                                     ", 3) RGB in 0..1, got " + (a ? shape_of(a) : std::string("a non-numeric value")));
                 auto v = a.unchecked<2>();
                 for (size_t i = 0; i < n; ++i) mats[i].albedo = {v(i, 0), v(i, 1), v(i, 2)};
               }
             }
             Light l;
             if (light) {
               if (!light_pos_cam.is_none() || !light_color.is_none())
                 throw FormatError("Renderer.render: give either light or light_pos_cam/light_color, not both");
               l = *light;
             } else {
               l.ambient = ambient;
               if (!light_pos_cam.is_none()) l.position_cam = vector3(light_pos_cam, "Renderer.render: light_pos_cam");
               if (!light_color.is_none()) l.color = vector3(light_color, "Renderer.render: light_color");
             }
             cv::Mat bg = background.is_none() ? cv::Mat() : background_bgr(r.camera(), background);
             RenderOutput out;
             {
               py::gil_scoped_release release;
               out = r.render(poses, mats, l, bg);
             }
             cv::Mat rgb;
             cv::cvtColor(out.color, rgb, cv::COLOR_BGR2RGB);
             py::dict d = depth_label_dict(out);
             d["image"] = image_array<uint8_t>(rgb, 3);
             return d;
           },
           py::arg("poses_cam"), py::arg("albedo") = py::none(), py::arg("light_pos_cam") = py::none(),
           py::arg("ambient") = 0.25f, py::arg("specular") = 0.3f, py::arg("shininess") = 32.f,
           py::arg("background") = py::none(), py::arg("light_color") = py::none(),
           py::arg("materials") = py::none(), py::arg("light") = py::none(),
           "poses_cam (n, 4, 4) float64 T_cam_mesh; albedo (n, 3) RGB 0..1 (default 0.7 grey); light_pos_cam (3,) "
           "(default (0, -0.3, 0)); background None or (H, W, 3) uint8 RGB. Or materials=list[Material] and "
           "light=Light instead. Returns dict image (H, W, 3) uint8 RGB, depth (H, W) float32 camera z "
           "(inf: empty), label (H, W) int32 mesh index (-1: empty).")
      .def("render_depth_labels",
           [](Renderer& r, py::object poses_cam) {
             const std::vector<Pose> poses = checked_poses(r, poses_cam, "render_depth_labels");
             RenderOutput out;
             {
               py::gil_scoped_release release;
               out = r.render_depth_labels(poses);
             }
             return depth_label_dict(out);
           },
           py::arg("poses_cam"),
           "Occlusion image, one sample per pixel centre: dict depth (H, W) float32, label (H, W) int32.")
      .def("__repr__", [](const Renderer& r) {
        return "<linktrack.Renderer " + std::to_string(r.num_meshes()) + " meshes on " + r.device_name() + ", " +
               std::to_string(r.camera().width()) + "x" + std::to_string(r.camera().height()) + ", supersample " +
               std::to_string(r.supersample()) + ">";
      });
}

}  // namespace linktrack::py_bind
