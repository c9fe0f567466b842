#include "armada/env/task_source.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

using namespace armada;

TEST(TaskList, ReturnsTheTasksItWasBuiltFrom) {
  const auto tasks = sample_tasks(ArmModel::ur5(), 0, 6, 1, 3, true, 11, 1);
  const TaskList list(tasks);
  EXPECT_EQ(list.size(), 6);
  EXPECT_EQ(list.max_arms(), 3);
  Task t;
  for (int i = 0; i < 6; ++i) {
    list.get(i, t);
    ASSERT_EQ(t.base_poses.size(), tasks[i].base_poses.size());
    EXPECT_EQ(t.start, tasks[i].start);
    EXPECT_EQ(t.goal, tasks[i].goal);
    EXPECT_EQ(t.goal_end, tasks[i].goal_end);
    EXPECT_EQ(t.speed, tasks[i].speed);
    EXPECT_EQ(t.difficulty, tasks[i].difficulty);
    for (size_t a = 0; a < t.base_poses.size(); ++a) {
      EXPECT_EQ(t.base_poses[a], tasks[i].base_poses[a]);
      EXPECT_EQ(t.target_poses[a], tasks[i].target_poses[a]);
    }
  }
  EXPECT_THROW(list.get(6, t), std::out_of_range);
}

TEST(TaskList, RejectsArraysOfTheWrongSize) {
  EXPECT_THROW(TaskList({2}, {0}, {0}, std::vector<double>(7), std::vector<double>(12), std::vector<double>(12),
                        std::vector<double>(12), std::vector<double>(14)),
               std::invalid_argument);
  EXPECT_THROW(TaskList({0}, {0}, {0}, {}, {}, {}, {}, {}), std::invalid_argument);
  EXPECT_THROW(TaskList({1}, {}, {0}, std::vector<double>(7), std::vector<double>(6), std::vector<double>(6),
                        std::vector<double>(6), std::vector<double>(7)),
               std::invalid_argument);
}

TEST(TaskSamplerSource, AKeyAlwaysGivesTheSameTaskWithinTheArmRange) {
  const TaskSamplerSource source(2, 3, false);
  EXPECT_EQ(source.size(), -1);
  EXPECT_EQ(source.max_arms(), 3);
  Task a, b;
  for (std::uint64_t key : {1ull, 99ull, 12345ull}) {
    source.get(key, a);
    source.get(key, b);
    EXPECT_TRUE(a.valid);
    EXPECT_EQ(a.start, b.start);
    EXPECT_GE(a.base_poses.size(), 2u);
    EXPECT_LE(a.base_poses.size(), 3u);
  }
  EXPECT_THROW(TaskSamplerSource(0, 2, false), std::invalid_argument);
  EXPECT_THROW(TaskSamplerSource(3, 2, false), std::invalid_argument);
}
