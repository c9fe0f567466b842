#include "armada/planning/expert.hpp"

#include <gtest/gtest.h>

using namespace armada;

TEST(PlanExperts, DemonstrationsReachTheTargetsAndDoNotDependOnThreads) {
  const TaskList tasks(sample_tasks(ArmModel::ur5(), 0, 24, 1, 3, false, 31, 2));
  std::vector<std::uint64_t> keys(24);
  for (int i = 0; i < 24; ++i) keys[i] = i;
  const auto one = plan_experts(tasks, keys, EnvConfig{}, ExpertOptions{}, 1);
  const auto two = plan_experts(tasks, keys, EnvConfig{}, ExpertOptions{}, 2);
  ASSERT_EQ(one.size(), 24u);
  int planned = 0;
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].task_key, i);
    EXPECT_EQ(one[i].plan.path, two[i].plan.path);
    EXPECT_EQ(one[i].actions, two[i].actions);
    if (!one[i].plan.success) continue;
    ++planned;
    EXPECT_TRUE(one[i].executed);
    EXPECT_TRUE(one[i].reached) << "task " << i;
    EXPECT_FALSE(one[i].collided);
    EXPECT_GT(one[i].steps, 0);
    EXPECT_EQ(one[i].waypoints.size() % (one[i].num_arms * kDof), 0u);
  }
  EXPECT_GE(planned, 20);
}
