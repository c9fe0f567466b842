#include "armada/env/multi_arm_env.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "env_test_util.hpp"

using namespace armada;
using armada::test::at_home;
using armada::test::base_at;
using armada::test::make_task;

namespace {
TeamConfiguration actions_of(int n, int joint, double value) {
  TeamConfiguration a = TeamConfiguration::Zero(n, kDof);
  a.col(joint).setConstant(value);
  return a;
}
// A goal that differs from home by `delta` on every joint: targets away from the start.
TeamConfiguration home_plus(int n, double delta) {
  TeamConfiguration q = at_home(n);
  q.array() += delta;
  return q;
}
}  // namespace

TEST(MultiArmEnv, ResetPutsArmsAtTheStartAndTargetsAtTheTaskPoses) {
  MultiArmEnv env;
  const Task task = make_task({base_at(0, 0), base_at(1.0, 0.2, 0.5)}, at_home(2), home_plus(2, 0.1));
  env.reset(task);
  const EnvData& d = env.data();
  EXPECT_EQ(d.num_arms, 2);
  EXPECT_EQ(d.steps, 0);
  EXPECT_TRUE(d.q.isApprox(task.start, 0));
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(transform_to_pose(d.target[i]).isApprox(task.target_poses[i], 1e-12));
    const Pose ee = end_effector_pose(ArmModel::ur5(), pose_to_transform(task.base_poses[i]), task.start.row(i).transpose());
    EXPECT_NEAR((d.ee[i].t - ee.head<3>()).norm(), 0, 1e-12);
  }
}

TEST(MultiArmEnv, SmallActionsFollowTheProportionalClosedForm) {
  EnvConfig c;
  MultiArmEnv env(c);
  env.reset(make_task({base_at(0, 0)}, at_home(1), home_plus(1, 0.3)));
  const double delta = 0.01;  // kp * delta is far below the velocity limit per substep
  env.step(actions_of(1, 2, delta));
  const double moved = delta * (1 - std::pow(1 - c.kp, c.substeps));
  EXPECT_NEAR(env.data().q(0, 2) - ArmModel::ur5().home()[2], moved, 1e-15);
  EXPECT_NEAR(env.data().q(0, 0) - ArmModel::ur5().home()[0], 0, 1e-15);
}

TEST(MultiArmEnv, LargeActionsAreLimitedByJointVelocityAndClipped) {
  EnvConfig c;
  MultiArmEnv a(c), b(c);
  const Task task = make_task({base_at(0, 0)}, at_home(1), home_plus(1, 0.3));
  a.reset(task);
  b.reset(task);
  a.step(actions_of(1, 0, 1.0));
  b.step(actions_of(1, 0, 25.0));  // clipped to 1 rad
  // kp * (target - q) stays above the limit 3.15 rad/s * (1/240) s for all 12 substeps.
  const double expected = c.substeps * ArmModel::ur5().velocity_limits()[0] * c.substep_dt;
  EXPECT_NEAR(a.data().q(0, 0) - ArmModel::ur5().home()[0], expected, 1e-12);
  EXPECT_EQ(a.data().q, b.data().q);
  // Non-finite actions are zero steps.
  MultiArmEnv n(c);
  n.reset(task);
  n.step(actions_of(1, 1, std::nan("")));
  EXPECT_TRUE(n.data().q.isApprox(task.start, 0));
}

TEST(MultiArmEnv, PositionLimitsClampTheJoints) {
  TeamConfiguration start = at_home(1);
  start(0, 0) = ArmModel::ur5().upper()[0] - 0.001;
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0)}, start, home_plus(1, 0.3)));
  env.step(actions_of(1, 0, 1.0));
  EXPECT_DOUBLE_EQ(env.data().q(0, 0), ArmModel::ur5().upper()[0]);
}

TEST(MultiArmEnv, ReachingEveryTargetTerminatesWithSuccessAndTheTeamReward) {
  EnvConfig c;
  MultiArmEnv env(c);
  env.reset(make_task({base_at(0, 0), base_at(1.2, 0)}, at_home(2), at_home(2)));
  const StepOutcome out = env.step(TeamConfiguration::Zero(2, kDof));
  EXPECT_TRUE(out.terminated);
  EXPECT_TRUE(out.success);
  EXPECT_FALSE(out.truncated);
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(env.data().reached[i]);
    EXPECT_DOUBLE_EQ(env.data().reward[i], c.reach_reward + c.team_reward);  // one substep
  }
  // Stepping a finished episode changes nothing and reports the same outcome.
  const TeamConfiguration q = env.data().q;
  const StepOutcome again = env.step(actions_of(2, 0, 1.0));
  EXPECT_TRUE(again.terminated && again.success);
  EXPECT_EQ(env.data().q, q);
  EXPECT_EQ(env.data().steps, 1);
}

TEST(MultiArmEnv, OneArmReachingGetsOnlyItsOwnReward) {
  EnvConfig c;
  c.max_steps = 2;
  MultiArmEnv env(c);
  TeamConfiguration goal = at_home(2);
  goal.row(1).array() += 0.4;
  env.reset(make_task({base_at(0, 0), base_at(1.2, 0)}, at_home(2), goal));
  const StepOutcome out = env.step(TeamConfiguration::Zero(2, kDof));
  EXPECT_FALSE(out.terminated);
  EXPECT_DOUBLE_EQ(env.data().reward[0], c.substeps * c.reach_reward);
  EXPECT_DOUBLE_EQ(env.data().reward[1], 0.0);
  EXPECT_TRUE(env.step(TeamConfiguration::Zero(2, kDof)).truncated);
}

TEST(MultiArmEnv, CollisionTerminatesWithThePenaltyAndAgreesWithTheChecker) {
  EnvConfig c;
  MultiArmEnv env(c);
  env.reset(make_task({base_at(0, 0)}, at_home(1), home_plus(1, 0.3)));
  StepOutcome out;
  for (int k = 0; k < 100 && !out.terminated; ++k) out = env.step(actions_of(1, 1, 1.0));  // shoulder down
  ASSERT_TRUE(out.terminated);
  EXPECT_FALSE(out.success);
  EXPECT_TRUE(out.collided);
  EXPECT_TRUE(env.data().collided[0]);
  EXPECT_LE(env.data().reward[0], c.collision_penalty + 1e-12);
  auto checker = make_collision_checker(*env.data().team);
  EXPECT_TRUE(checker->in_collision(env.data().q));
  EXPECT_FALSE(checker->in_collision(env.data().q_prev));
}

TEST(MultiArmEnv, TruncatesAfterMaxSteps) {
  EnvConfig c;
  c.max_steps = 3;
  MultiArmEnv env(c);
  env.reset(make_task({base_at(0, 0)}, at_home(1), home_plus(1, 0.3)));
  EXPECT_FALSE(env.step(TeamConfiguration::Zero(1, kDof)).truncated);
  EXPECT_FALSE(env.step(TeamConfiguration::Zero(1, kDof)).truncated);
  const StepOutcome out = env.step(TeamConfiguration::Zero(1, kDof));
  EXPECT_TRUE(out.truncated);
  EXPECT_FALSE(out.terminated);
}

TEST(MultiArmEnv, ObservationHoldsTheDocumentedLayoutInTheObserversFrame) {
  MultiArmEnv env;
  const std::vector<Pose> bases{base_at(0, 0), base_at(1.0, 0.0, M_PI / 2)};
  env.reset(make_task(bases, at_home(2), home_plus(2, 0.1)));
  env.step(actions_of(2, 2, 0.2));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  ASSERT_EQ(len, (std::vector<std::int32_t>{2, 2}));
  const EnvData& d = env.data();
  // Arm 1 observes arm 0 first, then itself.
  const float* own = o.data() + (1 * 2 + 1) * obs::kElementSize;
  const float* other = o.data() + (1 * 2 + 0) * obs::kElementSize;
  for (int k = 0; k < kDof; ++k) {
    EXPECT_FLOAT_EQ(own[obs::kJoints + k], static_cast<float>(d.q(1, k)));
    EXPECT_FLOAT_EQ(own[obs::kJointsPrev + k], static_cast<float>(d.q_prev(1, k)));
    EXPECT_FLOAT_EQ(other[obs::kJoints + k], static_cast<float>(d.q(0, k)));
  }
  // The observer's own base is the identity in its own frame.
  const float identity[7] = {0, 0, 0, 0, 0, 0, 1};
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(own[obs::kBase + k], identity[k], 1e-6);
  // Arm 0's base seen from arm 1 (at (1, 0), yaw 90 deg): at (0, 1), yaw -90 deg.
  EXPECT_NEAR(other[obs::kBase + 0], 0.0, 1e-6);
  EXPECT_NEAR(other[obs::kBase + 1], 1.0, 1e-6);
  EXPECT_NEAR(other[obs::kBase + 5], -std::sin(M_PI / 4), 1e-6);
  // The own end effector equals FK with an identity base.
  const Pose ee = end_effector_pose(ArmModel::ur5(), Transform::identity(), d.q.row(1).transpose());
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(own[obs::kEndEffector + k], ee[k], 1e-6);
  // Link positions: the last reference point is the base origin of the observed arm.
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(own[obs::kLinks + 27 + k], 0.0, 1e-6);
    EXPECT_NEAR(other[obs::kLinks + 27 + k], other[obs::kBase + k], 1e-6);
  }
}

TEST(MultiArmEnv, AfterResetThePreviousFramesRepeatTheCurrent) {
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0), base_at(0.8, 0.3)}, at_home(2), home_plus(2, 0.1)));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  for (int e = 0; e < 4; ++e) {
    const float* el = o.data() + e * obs::kElementSize;
    for (int k = 0; k < 6; ++k) EXPECT_EQ(el[obs::kJointsPrev + k], el[obs::kJoints + k]);
    for (int k = 0; k < 7; ++k) {
      EXPECT_EQ(el[obs::kEndEffectorPrev + k], el[obs::kEndEffector + k]);
      EXPECT_EQ(el[obs::kTargetPrev + k], el[obs::kTarget + k]);
    }
    for (int k = 0; k < 30; ++k) EXPECT_EQ(el[obs::kLinksPrev + k], el[obs::kLinks + k]);
  }
}

TEST(MultiArmEnv, NeighboursAreSortedByDecreasingDistanceAndLimitedToTheRadius) {
  MultiArmEnv env;
  // Arm 0 sees arm 2 (1.5 m) then arm 1 (0.7 m) then itself; arm 3 is 2.5 m away.
  env.reset(make_task({base_at(0, 0), base_at(0.7, 0), base_at(0, 1.5), base_at(-2.5, 0)}, at_home(4), at_home(4)));
  const EnvData& d = env.data();
  EXPECT_EQ(d.sequence_length[0], 3);
  EXPECT_EQ(d.neighbours[0 * d.capacity + 0], 2);
  EXPECT_EQ(d.neighbours[0 * d.capacity + 1], 1);
  EXPECT_EQ(d.neighbours[0 * d.capacity + 2], 0);
  EXPECT_EQ(d.sequence_length[3], 1);
  EXPECT_EQ(d.neighbours[3 * d.capacity + 0], 3);
}

TEST(MultiArmEnv, DynamicTargetsMoveAtTheTaskSpeedAndStopAtTheEnd) {
  const Task task = sample_task(ArmModel::ur5(), 1, true, task_seed(3, 1));
  ASSERT_TRUE(task.valid);
  ASSERT_GT(task.speed, 0);
  EnvConfig c;
  c.max_steps = 100000;
  MultiArmEnv env(c);
  env.reset(task);
  EXPECT_TRUE(transform_to_pose(env.data().target[0]).head<3>().isApprox(task.target_poses[0].head<3>(), 1e-9));
  double travelled = 0;
  const int steps = 20;
  for (int k = 0; k < steps; ++k) {
    const Vec3 before = env.data().target[0].t;
    env.step(TeamConfiguration::Zero(1, kDof));
    ASSERT_FALSE(env.data().done);
    travelled += (env.data().target[0].t - before).norm();
  }
  EXPECT_NEAR(travelled, task.speed * steps * 0.05, 0.02 * task.speed * steps * 0.05);
  for (int k = 0; k < 5000 && !env.data().done; ++k) env.step(TeamConfiguration::Zero(1, kDof));
  ASSERT_FALSE(env.data().done);
  {
    const Pose end = end_effector_pose(ArmModel::ur5(), pose_to_transform(task.base_poses[0]), task.goal_end.row(0).transpose());
    EXPECT_NEAR((env.data().target[0].t - end.head<3>()).norm(), 0, 1e-9);
  }
}

TEST(MultiArmEnv, BadTasksAreRejected) {
  MultiArmEnv env;
  Task t = make_task({base_at(0, 0), base_at(1, 0)}, at_home(2), at_home(2));
  t.start = at_home(1);
  EXPECT_THROW(env.reset(t), std::invalid_argument);
  Task outside = make_task({base_at(0, 0)}, at_home(1), at_home(1));
  outside.start(0, 2) = 4.0;  // elbow limit is pi
  EXPECT_THROW(env.reset(outside), std::invalid_argument);
  EXPECT_THROW(env.reset(Task{}), std::invalid_argument);
  EnvConfig bad;
  bad.kp = -1;
  EXPECT_THROW(MultiArmEnv{bad}, std::invalid_argument);
}
