// Forward and inverse kinematics of URDF arms: hand-computed poses, the
// shared snake's true joints against its true link poses, and the bad URDFs.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "linktrack/arm.h"
#include "linktrack/error.h"
#include "linktrack/sequence.h"
#include "linktrack/tum.h"
#include "test_util.h"

namespace linktrack {
namespace {

// A robot of three boxes: a revolute elbow about z with a nested rpy
// origin, a prismatic slide along x, and a fixed tool; the joints pass
// through a link without geometry.
std::string three_link_urdf(const std::string& extra = "") {
  return R"(<?xml version="1.0"?>
<robot name="t">
  <link name="world"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0 0 -0.1" rpy="3.14159265358979 0 0"/></joint>
  <link name="base"><visual><geometry><box size="0.02 0.02 0.1"/></geometry></visual></link>
  <joint name="elbow" type="revolute"><parent link="base"/><child link="mid"/>
    <origin xyz="0 0 0.1" rpy="0.3 -0.2 0.5"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <link name="mid"/>
  <joint name="slide" type="prismatic"><parent link="mid"/><child link="arm"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
  <link name="arm"><visual><origin xyz="0.05 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.01" length="0.1"/></geometry></visual></link>
  <joint name="tool_fixed" type="fixed"><parent link="arm"/><child link="tool"/><origin xyz="0.1 0 0" rpy="0 0 1"/></joint>
  <link name="tool"><visual><geometry><sphere radius="0.01"/></geometry></visual></link>
)" + extra + "</robot>\n";
}

Pose rpy_pose(double x, double y, double z, double r, double p, double yw) {
  Pose T = Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(yw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

TEST(Kinematics, ForwardMatchesHandComputedPoses) {
  test::TempDir dir;
  test::write_text(dir.path("r.urdf"), three_link_urdf());
  const Arm arm = Arm::from_urdf(dir.path("r.urdf"));
  ASSERT_NE(arm.kinematics(), nullptr);
  const Kinematics& k = *arm.kinematics();
  ASSERT_EQ(arm.num_links(), 3);
  EXPECT_EQ(arm.links()[0].name, "base");
  EXPECT_EQ(arm.links()[1].name, "arm");
  EXPECT_EQ(arm.links()[2].name, "tool");
  EXPECT_EQ(k.dof_names(), (std::vector<std::string>{"elbow", "slide"}));
  EXPECT_TRUE(k.root_is_world());
  EXPECT_EQ(k.group_dofs(1), (std::vector<int>{0, 1}));  // elbow and slide, through "mid"
  EXPECT_TRUE(k.group_dofs(2).empty());                  // the tool is bolted on

  const double th = 0.7, s = 0.13;
  Eigen::VectorXd q(2);
  q << th, s;
  const std::vector<Pose> T = k.link_poses(Pose::Identity(), q);
  const Pose base = rpy_pose(0, 0, -0.1, M_PI, 0, 0);
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(th, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Pose mid = base * rpy_pose(0, 0, 0.1, 0.3, -0.2, 0.5) * turn;
  const Pose arm_pose = mid * rpy_pose(0.05 + s, 0, 0, 0, 0, 0);
  const Pose tool = arm_pose * rpy_pose(0.1, 0, 0, 0, 0, 1);
  EXPECT_LT((T[0].matrix() - base.matrix()).norm(), 1e-12);
  EXPECT_LT((T[1].matrix() - arm_pose.matrix()).norm(), 1e-12);
  EXPECT_LT((T[2].matrix() - tool.matrix()).norm(), 1e-12);

  // The cone-model view: the elbow is base's distal point and arm's proximal one.
  EXPECT_LT((arm.links()[0].distal - Eigen::Vector3d(0, 0, 0.1)).norm(), 1e-12);
  EXPECT_EQ(arm.parent_link(1), 0);
  EXPECT_EQ(arm.parent_link(2), 1);
  // The cylinder's visual origin turns it along x: its mesh reaches 0.1 along x in the link frame.
  EXPECT_NEAR(arm.links()[1].mesh->bbox_max().x(), 0.1, 1e-6);
}

TEST(Kinematics, JacobianColumnsMatchFiniteDifferences) {
  test::TempDir dir;
  test::write_text(dir.path("r.urdf"), three_link_urdf());
  const Arm arm = Arm::from_urdf(dir.path("r.urdf"));
  const Kinematics& k = *arm.kinematics();
  Eigen::VectorXd q(2);
  q << -0.4, 0.05;
  const std::vector<JointMotion> m = k.motions(k.frame_poses(Pose::Identity(), q));
  const Eigen::Vector3d p(0.01, -0.02, 0.03);  // a point on the tool
  for (int d = 0; d < 2; ++d) {
    Eigen::VectorXd q1 = q;
    q1[d] += 1e-6;
    const Eigen::Vector3d x0 = k.link_poses(Pose::Identity(), q)[2] * p, x1 = k.link_poses(Pose::Identity(), q1)[2] * p;
    EXPECT_LT(((x1 - x0) / 1e-6 - m[d].velocity(x0)).norm(), 1e-5) << "dof " << d;
  }
}

TEST(Kinematics, InverseRecoversJointsWithinLimits) {
  test::TempDir dir;
  test::write_text(dir.path("r.urdf"), three_link_urdf());
  const Arm arm = Arm::from_urdf(dir.path("r.urdf"));
  const Kinematics& k = *arm.kinematics();
  std::mt19937 rng(test::test_seed());
  std::uniform_real_distribution<double> a(-1.9, 1.9), b(0.01, 0.19);
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd q(2);
    q << a(rng), b(rng);
    Pose root = Pose::Identity();
    const Eigen::VectorXd got = k.inverse(root, k.link_poses(root, q), {true, true, true}, Eigen::VectorXd::Zero(2));
    EXPECT_LT((got - q).norm(), 1e-6) << q.transpose() << " -> " << got.transpose();
  }
  // A target beyond the slide's limit ends on the limit.
  Eigen::VectorXd far(2);
  far << 0.3, 0.5;
  const Kinematics& kk = k;
  Pose root = Pose::Identity();
  std::vector<Pose> T = kk.link_poses(root, kk.clamp(far));
  T[1].translation() += (T[1].linear() * Eigen::Vector3d::UnitX()) * 0.3;
  T[2].translation() += (T[1].linear() * Eigen::Vector3d::UnitX()) * 0.3;
  const Eigen::VectorXd got = kk.inverse(root, T, {true, true, true}, Eigen::VectorXd::Zero(2));
  EXPECT_NEAR(got[1], 0.2, 1e-12);
}

TEST(Kinematics, SharedSnakeTrueJointsGiveTrueLinkPoses) {
  const std::string shared = test::shared_dir();
  if (shared.empty()) GTEST_SKIP() << "no shared folder";
  const std::string seq = shared + "/data/sample-snake8";
  const Arm arm = Arm::from_urdf(seq + "/arm/robot.urdf");
  const Kinematics& k = *arm.kinematics();
  ASSERT_EQ(arm.num_links(), 8);
  ASSERT_EQ(k.num_dofs(), 16);
  std::ifstream in(seq + "/gt_joints.csv");
  std::string header;
  std::getline(in, header);
  std::vector<std::string> names;
  std::stringstream hs(header);
  for (std::string c; std::getline(hs, c, ',');) names.push_back(c);
  ASSERT_EQ(names.size(), 17u);
  std::vector<int> column(16, -1);
  for (int d = 0; d < 16; ++d)
    for (size_t c = 1; c < names.size(); ++c)
      if (names[c] == k.dof(d).name) column[d] = static_cast<int>(c);
  for (int c : column) ASSERT_GT(c, 0);
  std::vector<std::map<int, Pose>> gt;
  for (const Link& l : arm.links()) gt.push_back(read_tum(seq + "/gt/" + l.name + ".txt", 30.0));
  int rows = 0;
  double worst_t = 0, worst_r = 0;
  for (std::string line; std::getline(in, line);) {
    std::vector<double> v;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) v.push_back(std::stod(c));
    const int frame = static_cast<int>(v[0]);
    Eigen::VectorXd q(16);
    for (int d = 0; d < 16; ++d) q[d] = v[column[d]];
    const std::vector<Pose> T = k.link_poses(Pose::Identity(), q);
    for (int l = 0; l < 8; ++l) {
      worst_t = std::max(worst_t, translation_distance(T[l], gt[l].at(frame)));
      worst_r = std::max(worst_r, rotation_angle(T[l], gt[l].at(frame)));
    }
    ++rows;
  }
  EXPECT_EQ(rows, 60);
  EXPECT_LT(worst_t, 1e-6);
  EXPECT_LT(worst_r, 1e-5);
  // And the way back: the true link poses give the true joints.
  Eigen::VectorXd q(16);
  std::vector<Pose> T0;
  for (int l = 0; l < 8; ++l) T0.push_back(gt[l].at(0));
  Pose root = Pose::Identity();
  q = k.inverse(root, T0, std::vector<bool>(8, true), Eigen::VectorXd::Zero(16));
  const std::vector<Pose> back = k.link_poses(root, q);
  for (int l = 0; l < 8; ++l) EXPECT_LT(translation_distance(back[l], T0[l]), 1e-6);
}

TEST(Kinematics, BadUrdfsNameTheElementAndTheProblem) {
  test::TempDir dir;
  auto write = [&](const std::string& text) {
    test::write_text(dir.path("bad.urdf"), text);
    return dir.path("bad.urdf");
  };
  EXPECT_THROW_MSG(Arm::from_urdf(write("<robot name='x'><link name='a'>")), FormatError, "bad.urdf: line 1: element <link> does not end");
  EXPECT_THROW_MSG(Arm::from_urdf(dir.path("none.urdf")), FileError, "none.urdf");
  std::string t = three_link_urdf();
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = t;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return write(s.replace(at, from.size(), to));
  };
  EXPECT_THROW_MSG(Arm::from_urdf(with("type=\"prismatic\"", "type=\"helical\"")), FormatError, "slide");
  EXPECT_THROW_MSG(Arm::from_urdf(with("<axis xyz=\"1 0 0\"/>", "<axis xyz=\"0 0 0\"/>")), FormatError, "joint 'slide': axis");
  EXPECT_THROW_MSG(Arm::from_urdf(with("lower=\"0\" upper=\"0.2\"", "lower=\"0.3\" upper=\"0.2\"")), FormatError,
                   "joint 'slide': limit: lower");
  EXPECT_THROW_MSG(Arm::from_urdf(with("<box size=\"0.02 0.02 0.1\"/>", "<mesh filename=\"missing.stl\"/>")), FileError,
                   "link 'base': mesh 'missing.stl': file not found");
  EXPECT_THROW_MSG(Arm::from_urdf(with("<box size=\"0.02 0.02 0.1\"/>", "<mesh filename=\"part.dae\"/>")), FormatError,
                   "link 'base': mesh 'part.dae': cannot load '.dae'");
  // A second root (urdfdom's own words, with the file) and a cycle.
  EXPECT_THROW_MSG(Arm::from_urdf(write(three_link_urdf("<link name=\"loose\"><visual><geometry><sphere radius=\"1\"/></geometry></visual></link>"))),
                   FormatError, "bad.urdf: not a valid URDF robot");
  EXPECT_THROW_MSG(Arm::from_urdf(write(three_link_urdf(
                       "<joint name=\"back\" type=\"fixed\"><parent link=\"tool\"/><child link=\"base\"/></joint>"))),
                   FormatError, "cycle");
}

TEST(Kinematics, PackageUrisResolveUnderNamedFoldersAndParents) {
  test::TempDir dir;
  std::filesystem::create_directories(dir.path("ws/my_robot/meshes"));
  std::filesystem::create_directories(dir.path("ws/my_robot/urdf"));
  test::write_bytes(dir.path("ws/my_robot/meshes/c.stl"), test::binary_stl(test::cube_corners(0.05f)));
  std::string t = three_link_urdf();
  const std::string from = "<box size=\"0.02 0.02 0.1\"/>";
  t.replace(t.find(from), from.size(), "<mesh filename=\"package://my_robot/meshes/c.stl\" scale=\"2 2 2\"/>");
  test::write_text(dir.path("ws/my_robot/urdf/r.urdf"), t);
  const Arm a = Arm::from_urdf(dir.path("ws/my_robot/urdf/r.urdf"));  // found above the URDF's folder
  EXPECT_NEAR(a.links()[0].mesh->bbox_max().x(), 0.1, 1e-6);         // scaled by 2
  test::write_text(dir.path("r.urdf"), t);
  EXPECT_THROW_MSG(Arm::from_urdf(dir.path("r.urdf")), FileError, "package 'my_robot' not found");
  EXPECT_NO_THROW(Arm::from_urdf(dir.path("r.urdf"), {dir.path("ws")}));
}

}  // namespace
}  // namespace linktrack
