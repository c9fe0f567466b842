#include "armada/robot/arm_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

using namespace armada;

namespace {
Vec3 frame_position(const ArmModel& m, const JointVector& q, const std::string& frame) {
  ArmData d(m);
  forward_kinematics(m, Transform::identity(), q, d);
  return d.frames[m.frame_index(frame)].t;
}
}  // namespace

TEST(ArmModel, Ur5HasUrdfLimitsAndHome) {
  const ArmModel& m = ArmModel::ur5();
  EXPECT_EQ(m.joints().size(), 6u);
  EXPECT_DOUBLE_EQ(m.upper()[0], 6.28318530718);
  EXPECT_DOUBLE_EQ(m.lower()[2], -3.14159265359);
  EXPECT_DOUBLE_EQ(m.velocity_limits()[0], 3.15);
  EXPECT_DOUBLE_EQ(m.velocity_limits()[5], 3.2);
  EXPECT_NEAR(m.home()[0], -M_PI, 1e-12);
  EXPECT_NEAR(m.home()[1], -M_PI / 2, 1e-12);
  EXPECT_EQ(m.reference_points().size(), 10u);
}

// At q = 0 the URDF chain gives, by hand: shoulder_lift rotates by pitch pi/2 so the upper arm's
// z points along world x; the offsets then add up to the well-known UR5 zero pose.
TEST(ArmModel, ForwardKinematicsAtZeroMatchesHandDerivedUrdfPoses) {
  const ArmModel& m = ArmModel::ur5();
  const JointVector q = JointVector::Zero();
  EXPECT_LT((frame_position(m, q, "shoulder_link") - Vec3(0, 0, 0.089159)).norm(), 1e-12);
  EXPECT_LT((frame_position(m, q, "upper_arm_link") - Vec3(0, 0.13585, 0.089159)).norm(), 1e-12);
  EXPECT_LT((frame_position(m, q, "forearm_link") - Vec3(0.425, 0.01615, 0.089159)).norm(), 1e-9);
  EXPECT_LT((frame_position(m, q, "wrist_1_link") - Vec3(0.81725, 0.01615, 0.089159)).norm(), 1e-9);
  EXPECT_LT((frame_position(m, q, "wrist_2_link") - Vec3(0.81725, 0.10915, 0.089159)).norm(), 1e-9);
  EXPECT_LT((frame_position(m, q, "wrist_3_link") - Vec3(0.81725, 0.10915, -0.005491)).norm(), 1e-9);
  EXPECT_LT((frame_position(m, q, "ee_link") - Vec3(0.81725, 0.23915, -0.005491)).norm(), 1e-9);
  EXPECT_LT((frame_position(m, q, "tool0") - Vec3(0.81725, 0.19145, -0.005491)).norm(), 1e-9);
  // ee_link orientation: Ry(pi) * Rz(pi/2).
  ArmData d(m);
  forward_kinematics(m, Transform::identity(), q, d);
  const Mat3 expected = (Eigen::AngleAxisd(M_PI, Vec3::UnitY()) * Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ())).toRotationMatrix();
  EXPECT_LT((d.frames[m.end_effector()].R - expected).norm(), 1e-9);
}

TEST(ArmModel, ShoulderPanRotatesTheWholeArmAboutZ) {
  const ArmModel& m = ArmModel::ur5();
  JointVector q = JointVector::Zero();
  q[0] = M_PI / 2;
  EXPECT_LT((frame_position(m, q, "ee_link") - Vec3(-0.23915, 0.81725, -0.005491)).norm(), 1e-9);
}

TEST(ArmModel, ElbowBendMovesForearmEndByHand) {
  // Elbow +pi/2 about the forearm's y axis (world y at q = 0) turns the forearm from world +x to -z.
  const ArmModel& m = ArmModel::ur5();
  JointVector q = JointVector::Zero();
  q[2] = M_PI / 2;
  EXPECT_LT((frame_position(m, q, "wrist_1_link") - Vec3(0.425, 0.01615, 0.089159 - 0.39225)).norm(), 1e-9);
}

TEST(ArmModel, BasePoseTransformsEveryFrame) {
  const ArmModel& m = ArmModel::ur5();
  const JointVector q = m.home();
  Transform base{Eigen::AngleAxisd(0.7, Vec3::UnitZ()).toRotationMatrix(), Vec3(1, -2, 0.5)};
  ArmData a(m), b(m);
  forward_kinematics(m, Transform::identity(), q, a);
  forward_kinematics(m, base, q, b);
  for (size_t i = 0; i < a.frames.size(); ++i) {
    EXPECT_LT((base.apply(a.frames[i].t) - b.frames[i].t).norm(), 1e-12);
  }
}

TEST(ArmModel, JacobianMatchesFiniteDifferences) {
  const ArmModel& m = ArmModel::ur5();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int trial = 0; trial < 20; ++trial) {
    JointVector q = JointVector::NullaryExpr([&](Eigen::Index) { return u(rng); });
    ArmData d(m);
    forward_kinematics(m, Transform::identity(), q, d);
    const Jacobian J = end_effector_jacobian(m, d);
    const double h = 1e-6;
    for (int j = 0; j < kDof; ++j) {
      JointVector qp = q;
      qp[j] += h;
      ArmData dp(m);
      forward_kinematics(m, Transform::identity(), qp, dp);
      const Vec3 v = (dp.frames[m.end_effector()].t - d.frames[m.end_effector()].t) / h;
      EXPECT_LT((v - J.block<3, 1>(0, j)).norm(), 1e-5);
      const Eigen::AngleAxisd w(dp.frames[m.end_effector()].R * d.frames[m.end_effector()].R.transpose());
      EXPECT_LT((w.axis() * w.angle() / h - J.block<3, 1>(3, j)).norm(), 1e-5);
    }
  }
}

TEST(ArmModel, IkRoundTripsRandomReachablePoses) {
  const ArmModel& m = ArmModel::ur5();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  int solved = 0;
  const int trials = 100;
  for (int trial = 0; trial < trials; ++trial) {
    const JointVector q = m.home() + JointVector::NullaryExpr([&](Eigen::Index) { return u(rng); });
    const Pose target = end_effector_pose(m, Transform::identity(), q);
    const IkResult r = inverse_kinematics(m, Transform::identity(), target, m.home());
    EXPECT_TRUE(m.within_limits(r.q));
    if (!r.success) continue;
    ++solved;
    const Pose got = end_effector_pose(m, Transform::identity(), r.q);
    EXPECT_LT((got.head<3>() - target.head<3>()).norm(), 1e-4);
  }
  EXPECT_GE(solved, 95);
}

TEST(ArmModel, IkPositionOnlyIgnoresOrientation) {
  const ArmModel& m = ArmModel::ur5();
  Pose target;
  target << 0.3, 0.3, 0.4, 0, 0, 0, 1;
  IkOptions opt;
  opt.position_only = true;
  const IkResult r = inverse_kinematics(m, Transform::identity(), target, m.home(), opt);
  EXPECT_TRUE(r.success);
  EXPECT_LT(r.position_error, 1e-4);
}

TEST(ArmModel, IkReportsFailureForUnreachableTarget) {
  const ArmModel& m = ArmModel::ur5();
  Pose target;
  target << 3.0, 0, 0, 0, 0, 0, 1;
  const IkResult r = inverse_kinematics(m, Transform::identity(), target, m.home());
  EXPECT_FALSE(r.success);
  EXPECT_GT(r.position_error, 1.0);
  EXPECT_TRUE(m.within_limits(r.q));
}

TEST(ArmModel, ReachBoundsEveryCapsule) {
  const ArmModel& m = ArmModel::ur5();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-6, 6);
  ArmData d(m);
  for (int trial = 0; trial < 500; ++trial) {
    JointVector q = JointVector::NullaryExpr([&](Eigen::Index) { return u(rng); });
    q[2] = std::clamp(q[2], -M_PI, M_PI);
    forward_kinematics(m, Transform::identity(), q, d);
    for (const auto& c : m.capsules()) {
      const double far = std::max(d.frames[c.frame].apply(c.a).norm(), d.frames[c.frame].apply(c.b).norm());
      EXPECT_LE(far + c.radius, m.reach());
    }
  }
}

TEST(ArmModel, RejectsMalformedYaml) {
  EXPECT_THROW(ArmModel::from_yaml_string("name: x\n"), std::invalid_argument);
  EXPECT_THROW(ArmModel::from_yaml_string("[unclosed"), std::invalid_argument);
  EXPECT_THROW(ArmModel::from_yaml_file("/nonexistent/model.yaml"), std::invalid_argument);
}

TEST(ArmModel, ShippedYamlFileMatchesEmbeddedModel) {
  const ArmModel file = ArmModel::from_yaml_file(ARMADA_SOURCE_DIR "/configs/robot/ur5.yaml");
  EXPECT_EQ(file.capsules().size(), ArmModel::ur5().capsules().size());
  EXPECT_DOUBLE_EQ(file.reach(), ArmModel::ur5().reach());
}
