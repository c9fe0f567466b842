#include "armada/planning/safety_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/multi_arm_env.hpp"
#include "armada/task/task_sampler.hpp"
#include "env_test_util.hpp"

using namespace armada;

namespace {

// Arm i's commanded configuration (its joints plus `action`) with its observed neighbours at
// their current joints, checked in the world frame: the reference for the filter, which checks
// the same team in the arm's own base frame from the observation alone.
bool arm_flagged(const MultiArmEnv& env, int i, const JointVector& commanded, double clearance) {
  const EnvData& d = env.data();
  const int len = d.sequence_length[i];
  std::vector<Pose> bases;
  TeamConfiguration Q(len, kDof);
  for (int k = 0; k < len; ++k) {
    const int j = d.neighbours[i * d.capacity + k];
    bases.push_back(d.task.base_poses[j]);
    if (j == i) {
      Q.row(k) = commanded.transpose();
    } else {
      Q.row(k) = d.q.row(j);
    }
  }
  const Team team(ArmModel::ur5(), bases);
  auto checker = make_clearance_checker(team, clearance);
  std::vector<char> flags;
  checker->colliding_arms(Q, flags);
  return flags[len - 1] != 0;
}

}  // namespace

// Over random 2-4 arm tasks and random actions (many of which drive an arm into a neighbour),
// every factor the filter applies is the first of its list that the world-frame reference
// passes: the clearance test first, contact alone where no factor keeps the clearance, and 0
// only where every factor collides. With reach < 1 the configuration checked is that fraction of
// the scaled action along it.
class SafetyFilterReach : public ::testing::TestWithParam<double> {};

TEST_P(SafetyFilterReach, AppliesTheFirstFactorTheWorldFrameCheckPasses) {
  SafetyFilterOptions options;
  options.clearance = 0.02;
  options.scales = {1.0, 0.5, 0.25};
  options.reach = GetParam();
  SafetyFilter filter(ArmModel::ur5(), options);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int scaled = 0, stopped = 0, total = 0;
  for (int t = 0; t < 24; ++t) {
    const int n = 2 + t % 3;
    MultiArmEnv env;
    env.reset(sample_task(ArmModel::ur5(), n, false, 100 + t));
    std::vector<float> o;
    std::vector<std::int32_t> len;
    env.observe(o, len);
    for (int trial = 0; trial < 6; ++trial) {
      TeamConfiguration a(n, kDof);
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < kDof; ++k) a(i, k) = u(rng) * (trial < 3 ? 1.0 : 0.3);
      TeamConfiguration filtered = a;
      std::vector<double> applied(n, -1.0);
      filter.filter(o.data(), len.data(), n, n, filtered.data(), applied.data());
      for (int i = 0; i < n; ++i) {
        ++total;
        double expected = 0.0;
        for (double clearance : {options.clearance, 0.0}) {
          for (double s : options.scales) {
            const JointVector c = env.data().q.row(i).transpose() + s * options.reach * a.row(i).transpose();
            if (!arm_flagged(env, i, c, clearance)) {
              expected = s;
              break;
            }
          }
          if (expected > 0) break;
        }
        EXPECT_EQ(applied[i], expected) << "task " << t << " arm " << i;
        for (int k = 0; k < kDof; ++k) EXPECT_DOUBLE_EQ(filtered(i, k), expected * a(i, k));
        scaled += applied[i] < 1;
        stopped += applied[i] == 0;
      }
    }
  }
  // The draws exercise every branch: untouched, scaled and stopped arms.
  EXPECT_GT(scaled, total / 20);
  EXPECT_GT(stopped, 0);
  EXPECT_LT(scaled, total);
  EXPECT_GT(filter.cached_teams(), 0);
  EXPECT_LE(filter.cached_teams(), SafetyFilter::cache_capacity());
}

INSTANTIATE_TEST_SUITE_P(CommandedAndStep, SafetyFilterReach, ::testing::Values(1.0, 0.43));

TEST(SafetyFilter, KeepsASafeActionAndStopsOneIntoANeighbour) {
  // Two arms 0.8 m apart at home; some joint step of arm 0 swings it into arm 1.
  using armada::test::at_home;
  using armada::test::base_at;
  using armada::test::make_task;
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0), base_at(0.8, 0)}, at_home(2), at_home(2)));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  SafetyFilter filter(ArmModel::ur5(), SafetyFilterOptions{});
  TeamConfiguration zero = TeamConfiguration::Zero(2, kDof);
  std::vector<double> applied(2);
  filter.filter(o.data(), len.data(), 2, 2, zero.data(), applied.data());
  EXPECT_EQ(applied[0], 1.0);  // standing still at a free configuration passes
  EXPECT_EQ(applied[1], 1.0);
  // Find a joint step for arm 0 that collides with arm 1 in the world frame.
  bool found = false;
  for (int k = 0; k < 3 && !found; ++k) {
    for (double step : {1.0, -1.0}) {
      JointVector c = env.data().q.row(0).transpose();
      c[k] += step;
      if (!arm_flagged(env, 0, c, 0.0)) continue;
      TeamConfiguration a = TeamConfiguration::Zero(2, kDof);
      a(0, k) = step;
      filter.filter(o.data(), len.data(), 2, 2, a.data(), applied.data());
      EXPECT_LT(applied[0], 1.0);
      EXPECT_DOUBLE_EQ(a(0, k), applied[0] * step);
      EXPECT_EQ(applied[1], 1.0);
      found = true;
      break;
    }
  }
  EXPECT_TRUE(found) << "no joint step of arm 0 reaches arm 1";
}

TEST(SafetyFilter, EmptySlotsAndBadInputs) {
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{-0.1, {1.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {0.5, 1.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0, 0.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0}, "no-such-backend"}),
               std::invalid_argument);
  for (double reach : {0.0, -0.5, 1.5, std::nan("")}) {
    EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0}, "native", reach}), std::invalid_argument)
        << reach;
  }
  SafetyFilter filter(ArmModel::ur5(), SafetyFilterOptions{});
  std::vector<float> o(2 * 107, 0.0f);
  std::vector<std::int32_t> len{0, 0};
  std::vector<double> a(12, 0.3), applied(2, -1.0);
  filter.filter(o.data(), len.data(), 2, 1, a.data(), applied.data());
  for (double x : a) EXPECT_EQ(x, 0.3);
  EXPECT_EQ(applied[0], 1.0);
  // A base pose whose quaternion is zero is not a pose: it throws before any action changes.
  std::vector<std::int32_t> one{1, 1};
  EXPECT_THROW(filter.filter(o.data(), one.data(), 2, 1, a.data(), applied.data()), std::invalid_argument);
  for (double x : a) EXPECT_EQ(x, 0.3);
}
