#include "armada/robot/transform.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace armada;

TEST(Transform, PoseRoundTripKeepsRotationAndTranslation) {
  Pose p;
  const double h = 0.3;
  p << 0.1, -0.2, 0.3, 0, std::sin(h), 0, std::cos(h);
  const Pose back = transform_to_pose(pose_to_transform(p));
  EXPECT_LT((back - p).norm(), 1e-12);
}

TEST(Transform, RejectsNonUnitQuaternion) {
  Pose p;
  p << 0, 0, 0, 0, 0, 0, 2.0;
  EXPECT_THROW(pose_to_transform(p), std::invalid_argument);
}

TEST(Transform, RejectsNaN) {
  Pose p;
  p << NAN, 0, 0, 0, 0, 0, 1.0;
  EXPECT_THROW(pose_to_transform(p), std::invalid_argument);
}

TEST(Transform, RpyMatchesUrdfConvention) {
  // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll). Pitch pi/2 maps local z onto world x.
  const Mat3 R = rpy_to_matrix(Vec3(0, M_PI / 2, 0));
  EXPECT_LT((R * Vec3::UnitZ() - Vec3::UnitX()).norm(), 1e-12);
  const Mat3 Y = rpy_to_matrix(Vec3(0, 0, M_PI / 2));
  EXPECT_LT((Y * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-12);
}

TEST(Transform, CompositionAndInverse) {
  Transform a{rpy_to_matrix(Vec3(0.1, 0.2, 0.3)), Vec3(1, 2, 3)};
  const Transform id = a * a.inverse();
  EXPECT_LT((id.R - Mat3::Identity()).norm(), 1e-12);
  EXPECT_LT(id.t.norm(), 1e-12);
}

TEST(Transform, RotationAngleBetween) {
  const Mat3 a = rpy_to_matrix(Vec3(0, 0, 0.25));
  EXPECT_NEAR(rotation_angle_between(a, Mat3::Identity()), 0.25, 1e-9);
}
