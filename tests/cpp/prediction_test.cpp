// Prediction: tracked links extrapolate their last motion (damped), the
// others keep their joints and follow their parents' prediction.
#include "linktrack/prediction.h"

#include <gtest/gtest.h>

#include "engine_fixtures.h"
#include "linktrack/error.h"
#include "linktrack/chain_align.h"
#include "linktrack/topology.h"

namespace linktrack {
namespace {

constexpr double kDeg = M_PI / 180.0;

Arm three_link_chain() {
  auto mesh = std::make_shared<const Mesh>(test::cylinder(0.012f, 0.08f, 8));
  std::vector<Link> links;
  std::vector<Joint> joints;
  for (int i = 0; i < 3; ++i) {
    Link l;
    l.name = "l" + std::to_string(i);
    l.mesh = mesh;
    l.proximal = Eigen::Vector3d(0, 0, -0.04);
    l.distal = Eigen::Vector3d(0, 0, 0.04);
    links.push_back(l);
    if (i > 0) joints.push_back({i - 1, i, 30.0});
  }
  return Arm::from_parts("chain3", std::move(links), std::move(joints), 0, Eigen::Vector3d::Zero(), "chain");
}

// The chain with each link bent by bends_deg[i] about x (the base about the mount).
std::vector<Pose> posture(const Arm& arm, const std::vector<double>& bends_deg) {
  std::vector<Pose> T(arm.num_links(), Pose::Identity());
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (int i = 0; i < arm.num_links(); ++i) {
    R = R * Eigen::AngleAxisd(bends_deg[i] * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
    T[i].linear() = R;
  }
  return close_chain(arm, T);
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() / kDeg;
}

TEST(Prediction, TrackedLinksExtrapolateTheirDampedMotion) {
  const Arm arm = three_link_chain();
  const std::vector<Pose> previous = posture(arm, {0, 10, 10}), last = posture(arm, {10, 10, 10});
  MotionParams p;
  p.damping = 0.5;
  const auto out = predict_link_poses(arm, last, previous, {true, true, true}, true, p);
  // The base turned by 10 degrees about the mount: half of it again.
  EXPECT_NEAR(angle_deg(last[0].linear(), out[0].linear()), 5.0, 1e-9);
  // Constant model, or no previous frame: the last poses.
  p.model = "constant";
  EXPECT_TRUE(predict_link_poses(arm, last, previous, {true, true, true}, true, p)[2].isApprox(last[2]));
  EXPECT_TRUE(predict_link_poses(arm, last, previous, {true, true, true}, false, MotionParams{})[2].isApprox(last[2]));
}

TEST(Prediction, UntrackedLinksKeepTheirJointsAndFollowTheirParent) {
  const Arm arm = three_link_chain();
  // Links 1 and 2 out of view: the filling swung link 2 by 8 degrees between
  // the frames (its joint answered the base's motion), which is no motion of its own.
  const std::vector<Pose> previous = posture(arm, {0, 10, 2}), last = posture(arm, {6, 10, 10});
  MotionParams p;
  const auto out = predict_link_poses(arm, last, previous, {true, false, false}, true, p);
  for (int l : {1, 2}) {
    const Pose rel_last = last[l - 1].inverse() * last[l], rel_out = out[l - 1].inverse() * out[l];
    EXPECT_TRUE(rel_out.isApprox(rel_last, 1e-9)) << "link " << l << " changed its joint";
  }
  // The base moved on (tracked), and the joints stay closed.
  EXPECT_GT(angle_deg(last[0].linear(), out[0].linear()), 1.0);
  for (double gap : joint_gaps(arm, out)) EXPECT_LT(gap, 1e-9);
  // An untracked base link stays where it was.
  const auto still = predict_link_poses(arm, last, previous, {false, false, false}, true, p);
  for (int l = 0; l < 3; ++l) EXPECT_TRUE(still[l].isApprox(last[l], 1e-9));
}

TEST(Prediction, WrongSizesAreErrors) {
  const Arm arm = three_link_chain();
  const std::vector<Pose> two(2, Pose::Identity()), three(3, Pose::Identity());
  EXPECT_THROW(predict_link_poses(arm, two, three, {true, true, true}, true, MotionParams{}), FormatError);
  EXPECT_THROW(predict_link_poses(arm, three, three, {true, true}, true, MotionParams{}), FormatError);
}

}  // namespace
}  // namespace linktrack
