#include "armada/env/task_source.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>
#include <vector>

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

TEST(TaskList, AViewReadsTheArraysWithoutCopyingAndKeepsItsOwnerAlive) {
  // Two tasks of 1 and 2 arms, every value distinct.
  auto arrays = std::make_shared<std::vector<std::vector<double>>>(7);
  const std::vector<size_t> sizes{2, 2, 21, 18, 18, 18, 21};
  double v = 0;
  for (size_t k = 0; k < 7; ++k) {
    for (size_t i = 0; i < sizes[k]; ++i) (*arrays)[k].push_back(v += 0.25);
  }
  auto span = [&](int k) { return TaskList::Span{(*arrays)[k].data(), (*arrays)[k].size()}; };
  std::weak_ptr<std::vector<std::vector<double>>> alive = arrays;
  auto owned = std::make_shared<TaskList>(std::vector<int>{1, 2}, (*arrays)[0], (*arrays)[1], (*arrays)[2],
                                          (*arrays)[3], (*arrays)[4], (*arrays)[5], (*arrays)[6]);
  auto view = std::make_shared<TaskList>(std::vector<int>{1, 2}, span(0), span(1), span(2), span(3), span(4),
                                         span(5), span(6), arrays);
  arrays.reset();
  ASSERT_FALSE(alive.expired());  // the view holds its owner
  Task a, b;
  for (int i = 0; i < 2; ++i) {
    owned->get(i, a);
    view->get(i, b);
    EXPECT_EQ(a.start, b.start);
    EXPECT_EQ(a.goal_end, b.goal_end);
    EXPECT_EQ(a.base_poses, b.base_poses);
    EXPECT_EQ(a.target_poses, b.target_poses);
    EXPECT_EQ(a.difficulty, b.difficulty);
  }
  EXPECT_EQ(b.speed, 0.5);
  EXPECT_EQ(b.base_poses[1][6], 25 * 0.25);  // task 1, arm 1: row 2, the last of 21 values after 4 others
  // The view holds the arm counts and the row index only; the owning list the arrays too.
  EXPECT_EQ(view->owned_bytes(), 2 * sizeof(int) + 3 * sizeof(long long));
  EXPECT_EQ(owned->owned_bytes(), view->owned_bytes() + 100 * sizeof(double));
  view.reset();
  EXPECT_TRUE(alive.expired());
  // A view is checked like a copy.
  std::vector<double> seven(7), six(6);
  EXPECT_THROW(TaskList({1}, {seven.data(), 1}, {seven.data(), 1}, {seven.data(), 7}, {six.data(), 6},
                        {six.data(), 6}, {six.data(), 6}, {seven.data(), 6}, nullptr),
               std::invalid_argument);
  EXPECT_THROW(TaskList({1}, {nullptr, 1}, {seven.data(), 1}, {seven.data(), 7}, {six.data(), 6}, {six.data(), 6},
                        {six.data(), 6}, {seven.data(), 7}, nullptr),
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
