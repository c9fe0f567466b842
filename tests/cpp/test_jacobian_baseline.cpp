#include "armada/planning/jacobian_baseline.hpp"

#include <gtest/gtest.h>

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
