#include "armada/planning/jacobian_baseline.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "armada/env/multi_arm_env.hpp"
#include "env_test_util.hpp"

using namespace armada;
using armada::test::at_home;
using armada::test::base_at;
using armada::test::make_task;

TEST(JacobianBaseline, ReachesANearbyTargetThroughTheEnv) {
  TeamConfiguration goal = at_home(1);
  goal.row(0) << -2.8, -1.3, 1.2, -1.4, -1.5, 0.3;
  MultiArmEnv env;
  env.reset(make_task({base_at(0.3, -0.2, 1.0)}, at_home(1), goal));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  StepOutcome out;
  for (int k = 0; k < 100 && !out.terminated; ++k) {
    env.observe(o, len);
    TeamConfiguration a(1, kDof);
    jacobian_baseline_actions(ArmModel::ur5(), o.data(), len.data(), 1, 1, JacobianBaselineOptions{}, a.data());
    EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0 + 1e-12);
    out = env.step(a);
  }
  EXPECT_TRUE(out.success);
  EXPECT_LT(env.data().steps, 60);
}

TEST(JacobianBaseline, EmptySlotsGetZeroActions) {
  std::vector<float> o(2 * 107, 0.0f);
  std::vector<std::int32_t> len{0, 0};
  std::vector<double> a(12, 5.0);
  jacobian_baseline_actions(ArmModel::ur5(), o.data(), len.data(), 2, 1, JacobianBaselineOptions{}, a.data());
  for (double x : a) EXPECT_EQ(x, 0.0);
}

// Homing: of two arms, the one whose end effector is within the radius of its target takes the
// baseline's step and the other keeps the planner's action; radius 0 homes none, a radius past
// both arms homes both, and a negative or NaN radius is refused.
TEST(JacobianBaseline, HomingReplacesTheActionsOfTheArmsNearTheirTargets) {
  TeamConfiguration start = at_home(2);
  TeamConfiguration goal = start;
  goal(0, 0) += 0.02;  // arm 0's target a few cm from it
  goal.row(1) << -2.8, -1.3, 1.2, -1.4, -1.5, 0.3;  // arm 1's far away
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0), base_at(1.5, 0)}, start, goal));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  const int capacity = len[0];
  TeamConfiguration planner = TeamConfiguration::Constant(2, kDof, 0.3);
  TeamConfiguration baseline(2, kDof);
  jacobian_baseline_actions(ArmModel::ur5(), o.data(), len.data(), 2, capacity, JacobianBaselineOptions{},
                            baseline.data());
  ASSERT_GT(baseline.row(0).cwiseAbs().maxCoeff(), 0.0);
  TeamConfiguration a = planner;
  EXPECT_EQ(home_near_targets(ArmModel::ur5(), o.data(), len.data(), 2, capacity, 0.1, JacobianBaselineOptions{},
                              a.data()),
            1);
  EXPECT_EQ(a.row(0), baseline.row(0));
  EXPECT_EQ(a.row(1), planner.row(1));
  a = planner;
  EXPECT_EQ(home_near_targets(ArmModel::ur5(), o.data(), len.data(), 2, capacity, 0.0, JacobianBaselineOptions{},
                              a.data()),
            0);
  EXPECT_EQ(a, planner);
  a = planner;
  EXPECT_EQ(home_near_targets(ArmModel::ur5(), o.data(), len.data(), 2, capacity, 10.0, JacobianBaselineOptions{},
                              a.data()),
            2);
  EXPECT_EQ(a, baseline);
  for (double bad : {-0.01, std::nan("")}) {
    EXPECT_THROW(home_near_targets(ArmModel::ur5(), o.data(), len.data(), 2, capacity, bad, JacobianBaselineOptions{},
                                   a.data()),
                 std::invalid_argument);
  }
}
