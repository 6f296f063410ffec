// Mesh, Arm and Camera for Python.
#include "common.h"
#include "linktrack/arm.h"
#include "linktrack/camera.h"
#include "linktrack/mesh.h"

namespace linktrack::py_bind {

namespace {

py::dict segment_table(const Mesh& m) {
  const auto& s = m.segments();
  const py::ssize_t n = static_cast<py::ssize_t>(s.size());
  py::array_t<int32_t> ends({n, py::ssize_t(2)}), faces({n, py::ssize_t(2)}), count(n);
  py::array_t<float> mid({n, py::ssize_t(3)}), n0({n, py::ssize_t(3)}), n1({n, py::ssize_t(3)}), dih(n);
  auto e = ends.mutable_unchecked<2>();
  auto f = faces.mutable_unchecked<2>();
  auto c = count.mutable_unchecked<1>();
  auto md = mid.mutable_unchecked<2>();
  auto a0 = n0.mutable_unchecked<2>();
  auto a1 = n1.mutable_unchecked<2>();
  auto d = dih.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    e(i, 0) = s[i].v0, e(i, 1) = s[i].v1;
    f(i, 0) = s[i].f0, f(i, 1) = s[i].f1;
    c(i) = s[i].face_count;
    d(i) = s[i].dihedral_deg;
    for (int k = 0; k < 3; ++k) md(i, k) = s[i].midpoint[k], a0(i, k) = s[i].n0[k], a1(i, k) = s[i].n1[k];
  }
  py::dict out;
  out["endpoints"] = ends;
  out["midpoint"] = mid;
  out["faces"] = faces;
  out["normal0"] = n0;
  out["normal1"] = n1;
  out["dihedral_deg"] = dih;
  out["face_count"] = count;
  return out;
}

}  // namespace

void bind_geometry(py::module_& m) {
  py::class_<Mesh, std::shared_ptr<Mesh>>(m, "Mesh", "A link's CAD model with its triangle and segment index tables.")
      .def_static("load", [](const std::string& path, double scale, double weld_tolerance, size_t face_budget,
                             double max_simplification_error_m) {
        MeshLoadOptions o;
        o.scale = scale;
        o.weld_tolerance = weld_tolerance;
        o.face_budget = face_budget;
        o.max_simplification_error_m = max_simplification_error_m;
        py::gil_scoped_release release;
        return std::make_shared<Mesh>(Mesh::load(path, o));
      }, py::arg("path"), py::arg("scale") = 1.0, py::arg("weld_tolerance") = 1e-6,
         py::arg("face_budget") = MeshLoadOptions{}.face_budget,
         py::arg("max_simplification_error_m") = MeshLoadOptions{}.max_simplification_error_m,
         "Loads STL (binary/ASCII), glTF/GLB or OBJ; welds vertices within weld_tolerance x bbox diagonal; "
         "simplifies a mesh of more than face_budget triangles (0: never) without moving its surface by more "
         "than max_simplification_error_m metres.")
      .def_property_readonly("source_triangles", &Mesh::source_triangles,
                             "triangles in the file (after welding), before any simplification")
      .def_property_readonly("simplified", &Mesh::simplified, "whether the load simplified the mesh")
      .def_property_readonly("simplification_error_m", &Mesh::simplification_error_m,
                             "largest surface deviation the simplification caused, metres (0 if not simplified)")
      .def_property_readonly("vertices", [](const Mesh& s) {
        py::array_t<float> a({static_cast<py::ssize_t>(s.vertices().size()), py::ssize_t(3)});
        auto v = a.mutable_unchecked<2>();
        for (size_t i = 0; i < s.vertices().size(); ++i)
          for (int k = 0; k < 3; ++k) v(i, k) = s.vertices()[i][k];
        return a;
      }, "(V, 3) float32 welded vertices, metres")
      .def_property_readonly("triangles", [](const Mesh& s) {
        py::array_t<int32_t> a({static_cast<py::ssize_t>(s.triangles().size()), py::ssize_t(3)});
        auto v = a.mutable_unchecked<2>();
        for (size_t i = 0; i < s.triangles().size(); ++i)
          for (int k = 0; k < 3; ++k) v(i, k) = s.triangles()[i].v[k];
        return a;
      }, "(T, 3) int32 vertex indices")
      .def_property_readonly("normals", [](const Mesh& s) {
        py::array_t<float> a({static_cast<py::ssize_t>(s.triangles().size()), py::ssize_t(3)});
        auto v = a.mutable_unchecked<2>();
        for (size_t i = 0; i < s.triangles().size(); ++i)
          for (int k = 0; k < 3; ++k) v(i, k) = s.triangles()[i].normal[k];
        return a;
      }, "(T, 3) float32 unit face normals")
      .def("segment_table", &segment_table,
           "The segment index table: dict of endpoints (E,2), midpoint (E,3), faces (E,2; -1 = none), "
           "normal0/normal1 (E,3), dihedral_deg (E,), face_count (E,)")
      .def_property_readonly("non_manifold_segments", &Mesh::non_manifold_segments)
      .def_property_readonly("degenerate_triangles", &Mesh::degenerate_triangles)
      .def_property_readonly("diameter", &Mesh::diameter)
      .def_property_readonly("centre", [](const Mesh& s) { return Eigen::Vector3d(s.centre().cast<double>()); })
      .def_property_readonly("bbox_min", [](const Mesh& s) { return Eigen::Vector3d(s.bbox_min().cast<double>()); })
      .def_property_readonly("bbox_max", [](const Mesh& s) { return Eigen::Vector3d(s.bbox_max().cast<double>()); })
      .def("write_stl", &Mesh::write_stl, py::arg("path"))
      .def("__repr__", [](const Mesh& s) {
        return "<linktrack.Mesh " + std::to_string(s.triangles().size()) + " triangles, " +
               std::to_string(s.segments().size()) + " segments from " + s.source() + ">";
      });

  py::class_<Link>(m, "Link")
      .def_readonly("name", &Link::name)
      .def_readonly("mesh_path", &Link::mesh_path)
      .def_readonly("scale", &Link::scale)
      .def_readonly("proximal", &Link::proximal)
      .def_readonly("distal", &Link::distal)
      .def_property_readonly("mesh", [](const Link& l) { return std::const_pointer_cast<Mesh>(l.mesh); })
      .def_property_readonly("length", &Link::length)
      .def_property_readonly("diameter", [](const Link& l) { return l.mesh->diameter(); })
      .def("__repr__", [](const Link& l) { return "<linktrack.Link " + l.name + ">"; });

  py::class_<Joint>(m, "Joint")
      .def_readonly("parent", &Joint::parent)
      .def_readonly("child", &Joint::child)
      .def_readonly("max_bend_deg", &Joint::max_bend_deg);

  py::class_<Kinematics>(m, "Kinematics",
                         "Typed joints of a URDF arm: q (radians or metres, in dof_names order) <-> link poses.")
      .def_property_readonly("num_dofs", &Kinematics::num_dofs)
      .def_property_readonly("dof_names", &Kinematics::dof_names)
      .def_property_readonly("dof_types", [](const Kinematics& k) {
        std::vector<std::string> out;
        for (int d = 0; d < k.num_dofs(); ++d) out.push_back(to_string(k.dof(d).type));
        return out;
      })
      .def_property_readonly("lower", &Kinematics::lower)
      .def_property_readonly("upper", &Kinematics::upper)
      .def_property_readonly("root_is_world", &Kinematics::root_is_world)
      .def("clamp", &Kinematics::clamp, py::arg("q"))
      .def("group_dofs", &Kinematics::group_dofs, py::arg("link"),
           "The dofs between a link and the arm link above it (its joint group).")
      .def("forward", [](const Kinematics& k, const Eigen::VectorXd& q, py::object root) {
             const Pose T_root = root.is_none() ? Pose::Identity() : pose_from_numpy(root, "forward: T_world_root");
             return poses_to_numpy(k.link_poses(T_root, q));
           }, py::arg("q"), py::arg("T_world_root") = py::none(),
           "T_world_link of every arm link, (n, 4, 4), at joint positions q (num_dofs,).")
      .def("inverse", [](const Kinematics& k, py::object poses, const Eigen::VectorXd& q0, py::object root, bool free_root) {
             const std::vector<Pose> T = poses_from_numpy(poses, "inverse: T_world_link");
             Pose T_root = root.is_none() ? Pose::Identity() : pose_from_numpy(root, "inverse: T_world_root");
             Eigen::VectorXd q;
             {
               py::gil_scoped_release release;
               q = k.inverse(T_root, T, std::vector<bool>(T.size(), true), q0, free_root);
             }
             return py::make_tuple(q, pose_to_numpy(T_root));
           }, py::arg("T_world_link"), py::arg("q0"), py::arg("T_world_root") = py::none(), py::arg("free_root") = false,
           "(q, T_world_root): the joint positions within the limits whose link poses are nearest T_world_link (n, 4, 4).");

  py::class_<Arm>(m, "Arm", "Links, joints and base mount from arm.json (format linkarm/1) or a URDF robot.")
      .def_static("from_json", &Arm::from_json, py::arg("path"))
      .def_static("from_urdf", &Arm::from_urdf, py::arg("path"), py::arg("package_dirs") = std::vector<std::string>{},
                  "A URDF robot: links with visual geometry are the arm's links; package:// names are looked up "
                  "under package_dirs, then the URDF's folder and its parents.")
      .def_static("load", &Arm::load, py::arg("path"), py::arg("package_dirs") = std::vector<std::string>{},
                  "arm.json or robot.urdf, by the extension.")
      .def_property_readonly("kinematics", &Arm::kinematics, py::return_value_policy::reference_internal,
                             "The typed joints of a URDF arm; None for the cone model.")
      .def("to_json", &Arm::to_json, py::arg("path"))
      .def_property_readonly("name", &Arm::name)
      .def_property_readonly("links", &Arm::links)
      .def_property_readonly("joints", &Arm::joints)
      .def_property_readonly("num_links", &Arm::num_links)
      .def_property_readonly("link_names", [](const Arm& a) {
        std::vector<std::string> n;
        for (const Link& l : a.links()) n.push_back(l.name);
        return n;
      })
      .def_property_readonly("base_link", &Arm::base_link)
      .def_property_readonly("base_world", &Arm::base_world)
      .def_property_readonly("order", &Arm::order)
      .def_property_readonly("source", &Arm::source)
      .def("parent_link", &Arm::parent_link, py::arg("link"))
      .def("find_link", &Arm::find_link, py::arg("name"))
      .def("__len__", &Arm::num_links)
      .def("__repr__", [](const Arm& a) {
        return "<linktrack.Arm " + a.name() + ": " + std::to_string(a.num_links()) + " links>";
      });

  py::class_<Camera>(m, "Camera", "Pinhole camera with OpenCV distortion; pixel (0,0) is the top-left pixel's centre.")
      .def(py::init([](const Eigen::Matrix3d& K, std::vector<double> dist, int width, int height) {
             return Camera(K, std::move(dist), width, height);
           }),
           py::arg("K"), py::arg("dist") = std::vector<double>{}, py::arg("width"), py::arg("height"))
      .def_static("from_file", &Camera::from_file, py::arg("path"),
                  "sequence.json (its camera block), a camera JSON, an OpenCV YAML/XML calibration or a ROS camera_info YAML")
      .def_property_readonly("K", &Camera::K)
      .def_property_readonly("dist", &Camera::dist)
      .def_property_readonly("width", &Camera::width)
      .def_property_readonly("height", &Camera::height)
      .def("project", [](const Camera& c, py::array_t<double, py::array::c_style | py::array::forcecast> pts) {
        if (pts.ndim() != 2 || pts.shape(1) != 3)
          throw FormatError("Camera.project: expected points of shape (n, 3), got " + shape_of(pts));
        py::array_t<double> out({pts.shape(0), py::ssize_t(2)});
        auto p = pts.unchecked<2>();
        auto o = out.mutable_unchecked<2>();
        for (py::ssize_t i = 0; i < pts.shape(0); ++i) {
          Eigen::Vector2d px = c.project({p(i, 0), p(i, 1), p(i, 2)});
          o(i, 0) = px.x(), o(i, 1) = px.y();
        }
        return out;
      }, py::arg("points_cam"), "(n,3) camera-frame points -> (n,2) pixels (with distortion; NaN behind the camera)")
      .def("undistort_pixels", [](const Camera& c, py::array_t<double, py::array::c_style | py::array::forcecast> px) {
        if (px.ndim() != 2 || px.shape(1) != 2)
          throw FormatError("Camera.undistort_pixels: expected pixels of shape (n, 2), got " + shape_of(px));
        py::array_t<double> out({px.shape(0), py::ssize_t(2)});
        auto p = px.unchecked<2>();
        auto o = out.mutable_unchecked<2>();
        for (py::ssize_t i = 0; i < px.shape(0); ++i) {
          Eigen::Vector2d u = c.undistort_pixel({p(i, 0), p(i, 1)});
          o(i, 0) = u.x(), o(i, 1) = u.y();
        }
        return out;
      }, py::arg("pixels"))
      .def("__repr__", [](const Camera& c) { return "<linktrack.Camera " + c.to_string() + ">"; });
}

}  // namespace linktrack::py_bind
