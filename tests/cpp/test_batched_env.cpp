#include "armada/env/batched_env.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "env_test_util.hpp"

using namespace armada;
using armada::test::at_home;
using armada::test::base_at;
using armada::test::make_task;

namespace {
std::shared_ptr<TaskList> mixed_tasks(int count, std::uint64_t seed) {
  return std::make_shared<TaskList>(sample_tasks(ArmModel::ur5(), 0, count, 1, 4, false, seed, 2));
}

// Runs `steps` steps of random actions and returns every output buffer concatenated as bytes.
std::vector<char> rollout(int threads, int steps) {
  BatchedEnvOptions o;
  o.num_envs = 6;
  o.threads = threads;
  BatchedEnv env(EnvConfig{}, mixed_tasks(20, 5), o);
  env.reset(42);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<double> actions(static_cast<size_t>(o.num_envs) * env.max_arms() * kDof);
  std::vector<char> bytes;
  auto append = [&](const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    bytes.insert(bytes.end(), c, c + n);
  };
  const size_t E = o.num_envs, A = env.max_arms();
  for (int s = 0; s < steps; ++s) {
    for (auto& a : actions) a = u(rng);
    env.step(actions.data());
    append(env.observations(), E * A * A * obs::kElementSize * sizeof(float));
    append(env.rewards(), E * A * sizeof(double));
    append(env.terminated(), E);
    append(env.truncated(), E);
    append(env.joint_positions(), E * A * kDof * sizeof(double));
    append(env.task_keys(), E * sizeof(std::uint64_t));
  }
  return bytes;
}
}  // namespace

TEST(BatchedEnv, TheSameSeedReproducesATrajectoryBitForBitOnAnyThreadCount) {
  const auto one = rollout(1, 40);
  EXPECT_EQ(one, rollout(1, 40));
  EXPECT_EQ(one, rollout(2, 40));
}

TEST(BatchedEnv, NextStepAutoresetStartsANewEpisodeOnTheStepAfterTheEnd) {
  // Start == goal: every episode succeeds on its first step.
  std::vector<Task> tasks{make_task({base_at(0, 0)}, at_home(1), at_home(1)),
                          make_task({base_at(0, 0), base_at(1, 0)}, at_home(2), at_home(2))};
  BatchedEnvOptions o;
  o.num_envs = 2;
  o.sequential = true;
  BatchedEnv env(EnvConfig{}, std::make_shared<TaskList>(tasks), o);
  env.reset(0);
  EXPECT_EQ(env.num_arms()[0], 1);
  EXPECT_EQ(env.num_arms()[1], 2);
  std::vector<double> zero(2 * env.max_arms() * kDof, 0.0);
  env.step(zero.data());
  EXPECT_TRUE(env.terminated()[0] && env.success()[0]);
  EXPECT_GT(env.rewards()[0], 1.0);
  EXPECT_EQ(env.episode_steps()[0], 1);
  env.step(zero.data());  // the reset step: no reward, not done, a fresh episode
  EXPECT_FALSE(env.terminated()[0] || env.truncated()[0]);
  EXPECT_EQ(env.rewards()[0], 0.0);
  EXPECT_EQ(env.episode_steps()[0], 0);
  EXPECT_EQ(env.task_keys()[0], 0u);  // sequential order wraps: tasks 0, 1, then 0, 1
  EXPECT_EQ(env.task_keys()[1], 1u);
  EXPECT_EQ(env.episodes_finished(), 2);
  // Empty arm slots stay zero.
  EXPECT_EQ(env.lengths()[0 * 2 + 1], 0);
  for (int k = 0; k < 2 * obs::kElementSize; ++k) ASSERT_EQ(env.observations()[(0 * 2 + 1) * 2 * obs::kElementSize + k], 0.0f);
}

TEST(BatchedEnv, WithoutAutoresetFinishedEnvsStayFinished) {
  BatchedEnvOptions o;
  o.autoreset = false;
  BatchedEnv env(EnvConfig{}, std::make_shared<TaskList>(std::vector<Task>{
                                  make_task({base_at(0, 0)}, at_home(1), at_home(1))}), o);
  env.reset(0);
  std::vector<double> zero(kDof, 0.0);
  env.step(zero.data());
  env.step(zero.data());
  EXPECT_TRUE(env.terminated()[0]);
  EXPECT_EQ(env.episode_steps()[0], 1);
  EXPECT_EQ(env.episodes_finished(), 1);
  env.reset_env(0);
  EXPECT_FALSE(env.terminated()[0]);
}

// The collision query counts add the checkers of finished episodes to the current ones.
TEST(BatchedEnv, CollisionQueriesCountEveryEpisode) {
  BatchedEnvOptions o;
  o.num_envs = 4;
  BatchedEnv env(EnvConfig{}, mixed_tasks(20, 9), o);
  env.reset(3);
  EXPECT_EQ(env.collision_queries()[0], o.num_envs) << "each reset checks its start";
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<double> actions(static_cast<size_t>(o.num_envs) * env.max_arms() * kDof);
  long long last = 0;
  for (int s = 0; s < 60; ++s) {
    for (auto& a : actions) a = u(rng);
    env.step(actions.data());
    const auto [checks, exact, gjk] = env.collision_queries();
    ASSERT_GT(checks, last) << "every step checks collisions, across resets too";
    ASSERT_LE(exact, checks);
    ASSERT_LE(gjk, exact);
    last = checks;
  }
  EXPECT_GT(env.episodes_finished(), 0);
  // One query per substep of every env's step at least.
  EXPECT_GE(last, 60LL * o.num_envs);
}

TEST(BatchedEnv, FlagsAgreeWithTheCheckerAndTheKinematics) {
  BatchedEnvOptions o;
  o.num_envs = 8;
  o.threads = 2;
  BatchedEnv env(EnvConfig{}, mixed_tasks(30, 9), o);
  env.reset(3);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> actions(static_cast<size_t>(o.num_envs) * env.max_arms() * kDof);
  int collisions = 0;
  const int A = env.max_arms();
  for (int s = 0; s < 60; ++s) {
    for (auto& a : actions) a = u(rng);
    env.step(actions.data());
    for (int e = 0; e < o.num_envs; ++e) {
      const EnvData& d = env.data(e);
      auto checker = make_collision_checker(*d.team);
      std::vector<char> flags;
      checker->colliding_arms(d.q, flags);
      for (int i = 0; i < d.num_arms; ++i) {
        ASSERT_EQ(env.collided()[e * A + i] != 0, flags[i] != 0);
        collisions += flags[i];
        const Pose ee = end_effector_pose(ArmModel::ur5(), d.team->base(i), d.q.row(i).transpose());
        const Pose target = transform_to_pose(d.target[i]);
        const double pe = (ee.head<3>() - target.head<3>()).norm();
        const double oe = rotation_angle_between(pose_to_transform(ee).R, d.target[i].R);
        EXPECT_NEAR(env.position_error()[e * A + i], pe, 1e-12);
        EXPECT_NEAR(env.orientation_error()[e * A + i], oe, 1e-6);
        EXPECT_EQ(env.reached()[e * A + i] != 0, pe < 0.02 && oe < 0.1);
        for (int k = 0; k < 7; ++k) EXPECT_NEAR(env.ee_poses()[(e * A + i) * 7 + k], ee[k], 1e-12);
      }
    }
  }
  EXPECT_GT(collisions, 0);  // random actions do collide: the check is not vacuous
}

TEST(BatchedEnv, TheCurriculumTightensTolerancesForEveryEnv) {
  EnvConfig c;
  c.curriculum.enabled = true;
  c.curriculum.window = 4;
  c.curriculum.levels = {{0.1, 0.2}, {0.03, 0.1}};
  BatchedEnvOptions o;
  o.num_envs = 2;
  BatchedEnv env(c, std::make_shared<TaskList>(std::vector<Task>{
                        make_task({base_at(0, 0)}, at_home(1), at_home(1))}), o);
  env.reset(0);
  EXPECT_DOUBLE_EQ(env.data(0).position_tolerance, 0.1);
  std::vector<double> zero(2 * kDof, 0.0);
  for (int s = 0; s < 4; ++s) env.step(zero.data());  // success, reset, success, reset
  EXPECT_EQ(env.curriculum()->level(), 1);
  EXPECT_DOUBLE_EQ(env.data(0).position_tolerance, 0.03);
  EXPECT_DOUBLE_EQ(env.data(1).orientation_tolerance, 0.1);
}

TEST(BatchedEnv, BadOptionsAreRejected) {
  auto tasks = mixed_tasks(4, 1);
  BatchedEnvOptions o;
  o.num_envs = 0;
  EXPECT_THROW(BatchedEnv(EnvConfig{}, tasks, o), std::invalid_argument);
  o.num_envs = 1;
  o.max_arms = 2;
  EXPECT_THROW(BatchedEnv(EnvConfig{}, tasks, o), std::invalid_argument);
  o.max_arms = 0;
  o.sequential = true;
  EXPECT_THROW(BatchedEnv(EnvConfig{}, std::make_shared<TaskSamplerSource>(1, 2, false), o), std::invalid_argument);
  EXPECT_THROW(BatchedEnv(EnvConfig{}, nullptr, BatchedEnvOptions{}), std::invalid_argument);
  BatchedEnv env(EnvConfig{}, tasks, BatchedEnvOptions{});
  std::vector<double> zero(env.max_arms() * kDof, 0.0);
  EXPECT_THROW(env.step(zero.data()), std::logic_error);  // before reset
}
