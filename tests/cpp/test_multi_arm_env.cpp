#include "armada/env/multi_arm_env.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "armada/task/task_sampler.hpp"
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
  // Radius 0 (Table 2's individualistic ablation): every arm observes itself alone.
  EnvConfig alone;
  alone.observation_radius = 0;
  MultiArmEnv solo(alone);
  solo.reset(make_task({base_at(0, 0), base_at(0.7, 0), base_at(0, 1.5)}, at_home(3), at_home(3)));
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(solo.data().sequence_length[i], 1);
    EXPECT_EQ(solo.data().neighbours[i * solo.data().capacity], i);
  }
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

namespace {
// The env's checker one configuration per query (batch_width 1): the env then judges substep by
// substep, as before it checked the substeps of a step together.
class OneAtATime final : public CollisionChecker {
 public:
  explicit OneAtATime(std::unique_ptr<CollisionChecker> inner) : CollisionChecker(inner->team()), inner_(std::move(inner)) {}
  bool in_collision(const TeamConfiguration& Q) override { return inner_->in_collision(Q); }
  bool in_collision_with_pose(const TeamConfiguration& Q, int frame, std::vector<Transform>& poses) override {
    return inner_->in_collision_with_pose(Q, frame, poses);
  }
  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    return inner_->colliding_arms(Q, colliding);
  }
  double min_distance(const TeamConfiguration& Q) override { return inner_->min_distance(Q); }
  double arm_distance(const TeamConfiguration& Q) override { return inner_->arm_distance(Q); }
  const char* backend() const override { return inner_->backend(); }

 private:
  std::unique_ptr<CollisionChecker> inner_;
};

// Arm i's observation with env_observe's cache forgotten: every field computed afresh.
std::vector<float> fresh_observation(const EnvModel& model, const EnvData& d) {
  d.observation_cache.episode = -1;
  std::vector<float> out(static_cast<size_t>(d.num_arms) * d.num_arms * obs::kElementSize);
  std::vector<std::int32_t> lengths(d.num_arms);
  env_observe(model, d, out.data(), d.num_arms, lengths.data());
  return out;
}
}  // namespace

// The substeps of a step are checked together where the checker has SIMD lanes to spare (teams
// of up to 4 arms), and observations reuse the previous step's fields: neither changes a bit of
// what the env computes. Two envs step the same tasks and actions, one checking a
// configuration per query and observing afresh; every field agrees exactly, at every step,
// with small and large actions (collisions and reaching both occur), static and moving targets.
TEST(MultiArmEnv, BatchedSubstepsAndCachedObservationsChangeNothing) {
  const ArmModel& arm = ArmModel::ur5();
  EnvConfig config;
  config.position_tolerance = 0.05;  // reaching happens within a random walk's episodes too
  const EnvModel model(config, arm);
  std::mt19937_64 rng(11);
  int steps = 0, collisions = 0, successes = 0;
  for (int arms : {1, 2, 3, 4, 6}) {
    for (bool dynamic : {false, true}) {
      const std::vector<Task> tasks = sample_tasks(arm, 0, 6, arms, arms, dynamic, 90 + arms, 1);
      for (size_t t = 0; t < tasks.size(); ++t) {
        const double scale = t % 2 ? 1.0 : 0.05;
        std::uniform_real_distribution<double> u(-scale, scale);
        EnvData batched, reference;
        env_reset(model, batched, tasks[t]);
        env_reset(model, reference, tasks[t]);
        reference.checker = std::make_unique<OneAtATime>(make_collision_checker(*reference.team, "native"));
        std::vector<float> obs(static_cast<size_t>(arms) * arms * obs::kElementSize);
        std::vector<std::int32_t> lengths(arms);
        for (int step = 0; step < 120 && !batched.done; ++step) {
          // A goal-directed step now and then, so that arms reach their targets.
          std::vector<double> a(static_cast<size_t>(arms) * kDof);
          for (int i = 0; i < arms; ++i) {
            for (int k = 0; k < kDof; ++k) {
              a[i * kDof + k] = step % 3 == 0 ? (tasks[t].goal(i, k) - batched.q(i, k)) : u(rng);
            }
          }
          const StepOutcome x = env_step(model, batched, a.data());
          const StepOutcome y = env_step(model, reference, a.data());
          ++steps;
          collisions += x.collided;
          successes += x.success;
          ASSERT_EQ(x.terminated, y.terminated);
          ASSERT_EQ(x.truncated, y.truncated);
          ASSERT_EQ(x.collided, y.collided);
          ASSERT_EQ(x.success, y.success);
          ASSERT_TRUE(batched.q == reference.q) << arms << " arms, task " << t << ", step " << step;
          ASSERT_EQ(batched.reward, reference.reward);
          ASSERT_EQ(batched.collided, reference.collided);
          ASSERT_EQ(batched.reached, reference.reached);
          if (arms > 1) {
            ASSERT_EQ(batched.position_error, reference.position_error);
            ASSERT_EQ(batched.orientation_error, reference.orientation_error);
          } else {
            // A lone arm's query takes its kinematics from forward_kinematics, a batch of its
            // substeps from the vector code (TeamKinematics::compute_block): the end effector's
            // pose may differ in its last bits.
            ASSERT_NEAR(batched.position_error[0], reference.position_error[0], 1e-12);
            ASSERT_NEAR(batched.orientation_error[0], reference.orientation_error[0], 1e-12);
          }
          for (int i = 0; i < arms; ++i) {
            ASSERT_EQ(batched.reached[i] != 0, batched.position_error[i] < batched.position_tolerance &&
                                                   batched.orientation_error[i] < batched.orientation_tolerance);
          }
          env_observe(model, batched, obs.data(), arms, lengths.data());
          ASSERT_EQ(obs, fresh_observation(model, reference)) << arms << " arms, task " << t << ", step " << step;
          // A second call in the same step gives the same observation (from the cache).
          std::vector<float> again(obs.size());
          env_observe(model, batched, again.data(), arms, lengths.data());
          ASSERT_EQ(obs, again);
        }
      }
    }
  }
  // Both regimes occurred.
  EXPECT_GT(collisions, 5);
  EXPECT_GT(successes, 2);
  EXPECT_GT(steps, 1000);
}
