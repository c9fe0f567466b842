// Behaviour every backend shares: verdict cases by construction and the motion check.
#include "armada/collision/collision_checker.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace armada;

namespace {
Pose at(double x, double y, double yaw = 0.0, double z = 0.0) {
  Pose p;
  p << x, y, z, 0, 0, std::sin(yaw / 2), std::cos(yaw / 2);
  return p;
}
TeamConfiguration same(int n, const JointVector& q) {
  TeamConfiguration Q(n, kDof);
  for (int i = 0; i < n; ++i) Q.row(i) = q.transpose();
  return Q;
}

class EveryBackend : public ::testing::TestWithParam<std::string> {};
}  // namespace

TEST_P(EveryBackend, HomeIsFreeForOneArm) {
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  const auto Q = same(1, ArmModel::ur5().home());
  EXPECT_FALSE(c->in_collision(Q));
  EXPECT_GT(c->min_distance(Q), 0.0);
}

TEST_P(EveryBackend, SeparatedArmsDoNotCollideAndOverlappingOnesDo) {
  const JointVector home = ArmModel::ur5().home();
  auto far = make_collision_checker(Team({at(0, 0), at(1.6, 0)}), GetParam());
  EXPECT_FALSE(far->in_collision(same(2, home)));
  // The same two arms with coincident bases overlap everywhere.
  auto near = make_collision_checker(Team({at(0, 0), at(0.05, 0, 0.3)}), GetParam());
  EXPECT_TRUE(near->in_collision(same(2, home)));
  std::vector<char> flags;
  EXPECT_TRUE(near->colliding_arms(same(2, home), flags));
  EXPECT_EQ(flags, (std::vector<char>{1, 1}));
  EXPECT_LE(near->min_distance(same(2, home)), 0.0);
}

TEST_P(EveryBackend, TouchingIsDecidedAtTheContactDistance) {
  // Slide arm 1 toward arm 0 along x; find the contact offset with the native distance and
  // check the backend's verdict just either side of it.
  const JointVector home = ArmModel::ur5().home();
  auto distance_at = [&](double x) {
    auto c = make_collision_checker(Team({at(0, 0), at(x, 0)}), "native");
    return c->min_distance(same(2, home));
  };
  double lo = 0.3, hi = 1.5;  // colliding at lo, free at hi
  ASSERT_LT(distance_at(lo), 0.0);
  ASSERT_GT(distance_at(hi), 0.0);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (distance_at(mid) < 0 ? lo : hi) = mid;
  }
  auto touching = make_collision_checker(Team({at(0, 0), at(lo - 1e-4, 0)}), GetParam());
  auto apart = make_collision_checker(Team({at(0, 0), at(hi + 1e-4, 0)}), GetParam());
  EXPECT_TRUE(touching->in_collision(same(2, home)));
  EXPECT_FALSE(apart->in_collision(same(2, home)));
  EXPECT_NEAR(apart->min_distance(same(2, home)), 1e-4, 2e-5);
}

TEST_P(EveryBackend, FoldedElbowIsSelfCollision) {
  // Elbow folded fully back: the wrist links land on the upper arm and shoulder. The base is
  // raised so the ground cannot be the cause.
  auto c = make_collision_checker(Team({at(0, 0, 0, 2.0)}), GetParam());
  JointVector q = ArmModel::ur5().home();
  q[2] = 3.1;
  EXPECT_TRUE(c->in_collision(same(1, q)));
  std::vector<char> flags;
  c->colliding_arms(same(1, q), flags);
  EXPECT_EQ(flags[0], 1);
}

TEST_P(EveryBackend, ArmReachingBelowTheTableHitsTheGround) {
  // Upper arm horizontal, elbow bent down by pi/2: the forearm points at the floor.
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  JointVector q;
  q << 0, 0, M_PI / 2, 0, 0, 0;
  EXPECT_TRUE(c->in_collision(same(1, q)));
  // The same configuration on a base 1 m up is free: it was the ground.
  auto raised = make_collision_checker(Team({at(0, 0, 0, 1.0)}), GetParam());
  EXPECT_FALSE(raised->in_collision(same(1, q)));
  EXPECT_GT(raised->min_distance(same(1, q)), 0.0);
}

TEST_P(EveryBackend, MotionCheckFindsACollisionInsideAnEdge) {
  // Two arms facing each other 1.2 m apart, reaching forward; both pan from -0.8 to +0.8 rad.
  // The ends are free, and half way (pan 0) the arms meet.
  auto c = make_collision_checker(Team({at(0, 0), at(1.2, 0, M_PI)}), GetParam());
  JointVector q = ArmModel::ur5().home();
  q[1] = -1.0;
  q[2] = 0.5;
  JointVector a = q, b = q, mid = q;
  a[0] = -0.8;
  b[0] = 0.8;
  mid[0] = 0.0;
  ASSERT_FALSE(c->in_collision(same(2, a)));
  ASSERT_FALSE(c->in_collision(same(2, b)));
  ASSERT_TRUE(c->in_collision(same(2, mid)));
  const long long before = c->checks();
  EXPECT_TRUE(c->motion_in_collision(same(2, a), same(2, b), 0.05));
  EXPECT_GT(c->checks(), before);
  // A coarse resolution that steps over the colliding stretch misses it, as specified.
  EXPECT_FALSE(c->motion_in_collision(same(2, a), same(2, b), 1.6));
}

TEST_P(EveryBackend, AConfigurationForAnotherTeamSizeIsRejected) {
  auto c = make_collision_checker(Team({at(0, 0), at(1.0, 0)}), GetParam());
  const JointVector home = ArmModel::ur5().home();
  std::vector<char> flags;
  for (int n : {1, 3, 9}) {
    EXPECT_THROW(c->in_collision(same(n, home)), std::invalid_argument) << n;
    EXPECT_THROW(c->colliding_arms(same(n, home), flags), std::invalid_argument) << n;
    EXPECT_THROW(c->min_distance(same(n, home)), std::invalid_argument) << n;
    EXPECT_THROW(c->motion_in_collision(same(2, home), same(n, home)), std::invalid_argument) << n;
  }
  EXPECT_FALSE(c->in_collision(same(2, home)));
}

TEST_P(EveryBackend, MotionBetweenFreeNearbyConfigurationsIsFree) {
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  JointVector a = ArmModel::ur5().home(), b = a;
  b[0] += 0.3;
  EXPECT_FALSE(c->motion_in_collision(same(1, a), same(1, b), 0.05));
  EXPECT_THROW(c->motion_in_collision(same(1, a), same(1, b), 0.0), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Backends, EveryBackend, ::testing::ValuesIn(available_collision_backends()),
                         [](const auto& info) { return info.param; });

TEST(CollisionChecker, UnknownBackendIsRejected) {
  EXPECT_THROW(make_collision_checker(Team({at(0, 0)}), "ode"), std::invalid_argument);
}

TEST(CollisionChecker, FclAndBulletAreBuilt) {
  // This build is expected to carry both cross-checking backends (Debian packages installed).
  const auto names = available_collision_backends();
  EXPECT_NE(std::find(names.begin(), names.end(), "fcl"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "bullet"), names.end());
}
