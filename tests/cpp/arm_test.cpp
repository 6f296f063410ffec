// arm.json loading and validation.
#include "linktrack/arm.h"

#include "linktrack/error.h"
#include "test_util.h"

namespace linktrack {
namespace {

struct ArmFiles {
  test::TempDir dir;
  ArmFiles() { test::write_bytes(dir.path("meshes/cube.stl"), test::binary_stl(test::cube_corners(0.05f))); }
  std::string write(const std::string& json) {
    test::write_text(dir.path("arm.json"), json);
    return dir.path("arm.json");
  }
};

std::string arm_json(const std::string& format = "linkarm/1", const std::string& joints =
    R"([{"parent": "a", "child": "b", "max_bend_deg": 30}, {"parent": "b", "child": "c"}])",
                     const std::string& mesh = "meshes/cube.stl", const std::string& extra_link = "") {
  return R"({"format": ")" + format + R"(", "name": "t",
   "links": [
    {"name": "a", "mesh": ")" + mesh + R"(", "proximal": [0, 0, -0.04], "distal": [0, 0, 0.04]},
    {"name": "b", "mesh": "meshes/cube.stl", "scale": 2.0, "proximal": [0, 0, -0.04], "distal": [0, 0, 0.04]},
    {"name": "c", "mesh": "meshes/cube.stl", "proximal": [0, 0, -0.04], "distal": [0, 0, 0.04]})" +
         extra_link + R"(],
   "joints": )" + joints + R"(,
   "base": {"link": "a", "world": [0, 0, -0.05]}})";
}

TEST(Arm, LoadsChain) {
  ArmFiles f;
  Arm arm = Arm::from_json(f.write(arm_json()));
  ASSERT_EQ(arm.num_links(), 3);
  EXPECT_EQ(arm.name(), "t");
  EXPECT_EQ(arm.order(), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(arm.parent_link(2), 1);
  EXPECT_EQ(arm.parent_link(0), -1);
  EXPECT_DOUBLE_EQ(arm.joints()[0].max_bend_deg, 30.0);
  EXPECT_DOUBLE_EQ(arm.joints()[1].max_bend_deg, 180.0);  // default: free
  EXPECT_NEAR(arm.links()[1].mesh->diameter(), 2 * 0.05 * std::sqrt(3.0), 1e-6);  // scale applied
  EXPECT_EQ(arm.links()[0].mesh, arm.links()[2].mesh);  // same file, same scale: shared
  EXPECT_NEAR(arm.links()[0].length(), 0.08, 1e-12);
}

TEST(Arm, SubtreeIsALinkAndEverythingHangingFromIt) {
  // A tree: a carries b and d, b carries c.
  ArmFiles f;
  Arm arm = Arm::from_json(f.write(arm_json(
      "linkarm/1", R"([{"parent": "a", "child": "b"}, {"parent": "b", "child": "c"}, {"parent": "a", "child": "d"}])",
      "meshes/cube.stl",
      R"(, {"name": "d", "mesh": "meshes/cube.stl", "proximal": [0, 0, -0.04], "distal": [0, 0, 0.04]})")));
  EXPECT_EQ(arm.subtree(0), (std::vector<int>{0, 1, 3, 2}));
  EXPECT_EQ(arm.subtree(1), (std::vector<int>{1, 2}));
  EXPECT_EQ(arm.subtree(2), (std::vector<int>{2}));
  EXPECT_EQ(arm.subtree(3), (std::vector<int>{3}));
}

TEST(Arm, RoundTripsThroughToJson) {
  ArmFiles f;
  Arm arm = Arm::from_json(f.write(arm_json()));
  arm.to_json(f.dir.path("copy.json"));
  Arm again = Arm::from_json(f.dir.path("copy.json"));
  EXPECT_EQ(again.num_links(), 3);
  EXPECT_DOUBLE_EQ(again.links()[1].scale, 2.0);
  EXPECT_TRUE(again.base_world().isApprox(Eigen::Vector3d(0, 0, -0.05)));
}

TEST(ArmBadInput, WrongFormat) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json("linkarm/9"))), FormatError,
                   "arm.json: format: expected \"linkarm/1\", found \"linkarm/9\"");
}

TEST(ArmBadInput, MissingKey) {
  ArmFiles f;
  std::string j = arm_json();
  j.replace(j.find(R"("proximal": [0, 0, -0.04], )"), 27, "");
  EXPECT_THROW_MSG(Arm::from_json(f.write(j)), FormatError, "links[0]: missing key 'proximal'");
}

TEST(ArmBadInput, UnknownLinkInJoint) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json("linkarm/1", R"([{"parent": "a", "child": "zz"}])"))),
                   FormatError, "joints[0].child: unknown link 'zz'");
}

TEST(ArmBadInput, Cycle) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json(
                       "linkarm/1", R"([{"parent": "a", "child": "b"}, {"parent": "c", "child": "c"}])"))),
                   FormatError, "its own parent");
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json(
                       "linkarm/1", R"([{"parent": "b", "child": "c"}, {"parent": "c", "child": "b"}])"))),
                   FormatError, "cycle through link");
}

TEST(ArmBadInput, TwoParents) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json(
                       "linkarm/1", R"([{"parent": "a", "child": "c"}, {"parent": "b", "child": "c"}])"))),
                   FormatError, "link 'c' has two parents");
}

TEST(ArmBadInput, DetachedLink) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json("linkarm/1", R"([{"parent": "a", "child": "b"}])"))),
                   FormatError, "link 'c' is not connected to the base link 'a'");
}

TEST(ArmBadInput, MissingMesh) {
  ArmFiles f;
  EXPECT_THROW_MSG(Arm::from_json(f.write(arm_json("linkarm/1", "[]", "meshes/nope.stl"))), FileError,
                   "links[0].mesh: file not found");
}

TEST(ArmBadInput, NonFiniteAndBadJson) {
  ArmFiles f;
  std::string j = arm_json();
  std::string big = j, nan = j;
  big.replace(big.find("0.04]}"), 4, "1e999");
  EXPECT_THROW_MSG(Arm::from_json(f.write(big)), FormatError, "arm.json: not valid JSON: number overflow");
  nan.replace(nan.find("0.04]}"), 4, "NaN");  // what Python's json module writes for nan
  EXPECT_THROW_MSG(Arm::from_json(f.write(nan)), FormatError, "arm.json: line 3, column");
  EXPECT_THROW_MSG(Arm::from_json(f.write("{\"format\": \"linkarm/1\",\n \"links\": [,]}")), FormatError,
                   "line 2");
  EXPECT_THROW_MSG(Arm::from_json(f.dir.path("absent.json")), FileError, "cannot open");
}

}  // namespace
}  // namespace linktrack
