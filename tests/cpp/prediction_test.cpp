// Prediction: tracked links extrapolate their last motion (damped), the
// others keep their joints and follow their parents' prediction.
#include "linktrack/prediction.h"

#include <gtest/gtest.h>

#include "engine_fixtures.h"
#include "linktrack/chain_align.h"
#include "linktrack/error.h"
#include "linktrack/topology.h"

namespace linktrack {
namespace {

constexpr double kDeg = M_PI / 180.0;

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

TEST(Prediction, TrackedLinksExtrapolateTheirDampedMotion) {
  const Arm arm = test::cylinder_chain(3, 0.08f, 30.0);
  const std::vector<Pose> previous = posture(arm, {0, 10, 10}), last = posture(arm, {10, 10, 10});
  MotionParams p;
  p.damping = 0.5;
  const auto out = predict_link_poses(arm, last, previous, {true, true, true}, true, p);
  // The base turned by 10 degrees about the mount: half of it again.
  EXPECT_NEAR(rotation_angle(last[0], out[0]) / kDeg, 5.0, 1e-9);
  // Constant model, or no previous frame: the last poses.
  p.model = MotionModel::Constant;
  EXPECT_TRUE(predict_link_poses(arm, last, previous, {true, true, true}, true, p)[2].isApprox(last[2]));
  EXPECT_TRUE(predict_link_poses(arm, last, previous, {true, true, true}, false, MotionParams{})[2].isApprox(last[2]));
}

TEST(Prediction, UntrackedLinksKeepTheirJointsAndFollowTheirParent) {
  const Arm arm = test::cylinder_chain(3, 0.08f, 30.0);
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
  EXPECT_GT(rotation_angle(last[0], out[0]) / kDeg, 1.0);
  for (double gap : joint_gaps(arm, out)) EXPECT_LT(gap, 1e-9);
  // An untracked base link stays where it was.
  const auto still = predict_link_poses(arm, last, previous, {false, false, false}, true, p);
  for (int l = 0; l < 3; ++l) EXPECT_TRUE(still[l].isApprox(last[l], 1e-9));
}

TEST(Prediction, WrongSizesAreErrors) {
  const Arm arm = test::cylinder_chain(3, 0.08f, 30.0);
  const std::vector<Pose> two(2, Pose::Identity()), three(3, Pose::Identity());
  EXPECT_THROW(predict_link_poses(arm, two, three, {true, true, true}, true, MotionParams{}), FormatError);
  EXPECT_THROW(predict_link_poses(arm, three, three, {true, true}, true, MotionParams{}), FormatError);
}

}  // namespace
}  // namespace linktrack
