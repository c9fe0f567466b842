#include "armada/task/task_sampler.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "armada/collision/collision_checker.hpp"

using namespace armada;

namespace {
Pose at(double x, double y) {
  Pose p;
  p << x, y, 0, 0, 0, 0, 1;
  return p;
}
// Fraction of one hemisphere of radius r inside a sphere of radius r at distance d: half the
// lens of two equal spheres, pi (4r + d)(2r - d)^2 / 12, over the hemisphere's volume.
double two_arm_fraction(double d, double r) {
  if (d >= 2 * r) return 0.0;
  const double lens = M_PI * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12.0;
  return 0.5 * lens / (2.0 / 3.0 * M_PI * r * r * r);
}
}  // namespace

TEST(TaskSampler, DifficultyMatchesTheAnalyticTwoArmFractionWithin0005) {
  for (double d : {0.3, 0.5, 0.8, 1.2, 1.6}) {
    const double grid = layout_difficulty({at(0, 0), at(d, 0)}, 0.85, 40);
    EXPECT_NEAR(grid, two_arm_fraction(d, 0.85), 0.005) << "d = " << d;
  }
  EXPECT_DOUBLE_EQ(layout_difficulty({at(0, 0)}, 0.85, 40), 0.0);
  EXPECT_DOUBLE_EQ(layout_difficulty({at(0, 0), at(2.0, 0)}, 0.85, 40), 0.0);
}

TEST(TaskSampler, TasksAreValidCollisionFreeAndWithinLimits) {
  const ArmModel& m = ArmModel::ur5();
  for (int n = 1; n <= 4; ++n) {
    for (std::uint64_t s = 0; s < 5; ++s) {
      const Task t = sample_task(m, n, true, task_seed(7, s));
      ASSERT_TRUE(t.valid);
      ASSERT_EQ(static_cast<int>(t.base_poses.size()), n);
      auto checker = make_collision_checker(Team(m, t.base_poses));
      EXPECT_FALSE(checker->in_collision(t.start));
      EXPECT_FALSE(checker->in_collision(t.goal));
      EXPECT_FALSE(checker->in_collision(t.goal_end));
      for (int i = 0; i < n; ++i) {
        EXPECT_TRUE(m.within_limits(t.start.row(i).transpose()));
        const Pose fk = end_effector_pose(m, pose_to_transform(t.base_poses[i]), t.goal.row(i).transpose());
        EXPECT_LT((fk - t.target_poses[i]).norm(), 1e-12);
        for (int j = 0; j < i; ++j) {
          EXPECT_GT((t.base_poses[i].head<3>() - t.base_poses[j].head<3>()).norm(), 0.3);
        }
      }
      EXPECT_GE(t.speed, 0.01);
      EXPECT_LE(t.speed, 0.15);
      EXPECT_GE(t.difficulty, 0.0);
      EXPECT_LE(t.difficulty, 1.0);
    }
  }
}

TEST(TaskSampler, SameSeedSameTaskWhateverTheThreadCount) {
  const auto one = sample_tasks(ArmModel::ur5(), 10, 24, 1, 4, false, 3, 1);
  const auto two = sample_tasks(ArmModel::ur5(), 10, 24, 1, 4, false, 3, 2);
  ASSERT_EQ(one.size(), two.size());
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].start, two[i].start);
    EXPECT_EQ(one[i].goal, two[i].goal);
    EXPECT_EQ(one[i].difficulty, two[i].difficulty);
    EXPECT_EQ(static_cast<int>(one[i].base_poses.size()), 1 + static_cast<int>((10 + i) % 4));
  }
}

TEST(TaskSampler, BadInputIsRejected) {
  EXPECT_THROW(sample_task(ArmModel::ur5(), 0, false, 1), std::invalid_argument);
  EXPECT_THROW(sample_tasks(ArmModel::ur5(), 0, 1, 3, 2, false, 1, 1), std::invalid_argument);
  // Bases forced 5 m apart with 1 m steps: no layout exists, the task reports failure.
  TaskSamplerOptions impossible;
  impossible.min_base_distance = 5.0;
  impossible.max_layouts = 3;
  EXPECT_FALSE(sample_task(ArmModel::ur5(), 3, false, 1, impossible).valid);
}
