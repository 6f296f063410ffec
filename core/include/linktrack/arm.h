// The arm: rigid links (each a mesh with its two joint points), joints that
// form a tree, and the base mount (format `linkarm/1`, see the shared
// sequence-format spec). Loading validates everything a tracker relies on:
// unknown link names, cycles, a link with two parents, missing meshes and
// non-finite numbers are FormatError/FileError naming the file and field.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "linktrack/kinematics.h"
#include "linktrack/mesh.h"
#include "linktrack/pose.h"

namespace linktrack {

struct Link {
  std::string name;
  std::string mesh_path;  // as resolved (absolute or relative to the working dir)
  double scale = 1.0;
  Eigen::Vector3d proximal = Eigen::Vector3d::Zero();  // link frame, metres
  Eigen::Vector3d distal = Eigen::Vector3d::Zero();
  std::shared_ptr<const Mesh> mesh;  // shared: links may use the same file

  Eigen::Vector3d axis() const { return (distal - proximal).normalized(); }
  double length() const { return (distal - proximal).norm(); }
};

struct Joint {
  int parent = -1, child = -1;  // link indices
  double max_bend_deg = 180.0;
};

class Arm {
 public:
  // Reads arm.json and the meshes it names (relative to the file).
  static Arm from_json(const std::string& path);
  // Reads a URDF robot (urdf.cpp): the links with visual geometry are the
  // arm's links (several visuals of a link form one mesh, in the link
  // frame), the joints between them its kinematics(). `package://NAME/...`
  // mesh names are looked up under package_dirs, then under the URDF's
  // folder and its parents.
  static Arm from_urdf(const std::string& path, const std::vector<std::string>& package_dirs = {});
  // arm.json or robot.urdf, by the file's extension.
  static Arm load(const std::string& path, const std::vector<std::string>& package_dirs = {});
  // Builds an arm from parts already in memory; validates like from_json.
  static Arm from_parts(std::string name, std::vector<Link> links, std::vector<Joint> joints,
                        int base_link, Eigen::Vector3d base_world, const std::string& where);
  // Writes arm.json (mesh paths written relative to the file's folder when
  // they lie below it).
  void to_json(const std::string& path) const;

  const std::string& name() const { return name_; }
  const std::vector<Link>& links() const { return links_; }
  const std::vector<Joint>& joints() const { return joints_; }
  int num_links() const { return static_cast<int>(links_.size()); }
  int base_link() const { return base_link_; }
  const Eigen::Vector3d& base_world() const { return base_world_; }
  const std::string& source() const { return source_; }
  // The typed joints of a URDF arm; null for the cone model (linkarm/1),
  // whose joints are spherical: each link turns freely about its proximal
  // point within its bend cone.
  const Kinematics* kinematics() const { return kinematics_.get(); }

  int find_link(const std::string& name) const;  // -1 when absent
  // Index into joints() of the joint whose child is `link`, -1 for the base.
  int parent_joint(int link) const { return parent_joint_[link]; }
  int parent_link(int link) const;
  const std::vector<int>& child_joints(int link) const { return child_joints_[link]; }
  // `link` and every link hanging from it, parents before children.
  std::vector<int> subtree(int link) const;
  // Links from the base outwards (every parent before its children).
  const std::vector<int>& order() const { return order_; }

 private:
  void validate_and_index(const std::string& where);

  std::string name_, source_;
  std::vector<Link> links_;
  std::vector<Joint> joints_;
  int base_link_ = 0;
  Eigen::Vector3d base_world_ = Eigen::Vector3d::Zero();
  std::vector<int> parent_joint_;
  std::vector<std::vector<int>> child_joints_;
  std::vector<int> order_;
  std::shared_ptr<const Kinematics> kinematics_;
};

}  // namespace linktrack
