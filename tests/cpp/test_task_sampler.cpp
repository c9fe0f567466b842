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

TEST(TaskSampler, SpreadIkSeedsGiveOtherBranchesOfValidTasksAndLeaveTheDefaultAlone) {
  const ArmModel& m = ArmModel::ur5();
  TaskSamplerOptions spread;
  spread.ik_seed_spread = 2.0;
  TaskSamplerOptions zero;  // the default, spelled out
  zero.ik_seed_spread = 0.0;
  double far_from_home = 0, at_home = 0;
  for (std::uint64_t s = 0; s < 8; ++s) {
    const Task base = sample_task(m, 2, false, task_seed(11, s));
    const Task same = sample_task(m, 2, false, task_seed(11, s), zero);
    EXPECT_EQ(base.goal, same.goal);
    const Task t = sample_task(m, 2, false, task_seed(11, s), spread);
    ASSERT_TRUE(t.valid);
    auto checker = make_collision_checker(Team(m, t.base_poses));
    EXPECT_FALSE(checker->in_collision(t.start));
    EXPECT_FALSE(checker->in_collision(t.goal));
    for (int i = 0; i < 2; ++i) {
      EXPECT_TRUE(m.within_limits(t.goal.row(i).transpose()));
      const Pose fk = end_effector_pose(m, pose_to_transform(t.base_poses[i]), t.goal.row(i).transpose());
      EXPECT_LT((fk - t.target_poses[i]).norm(), 1e-12);
      far_from_home += (t.goal.row(i).transpose() - m.home()).cwiseAbs().maxCoeff();
      at_home += (base.goal.row(i).transpose() - m.home()).cwiseAbs().maxCoeff();
    }
  }
  // Seeded away from home, the solutions lie farther from it on average.
  EXPECT_GT(far_from_home, at_home);
  for (double bad : {-0.1, std::nan("")}) {
    TaskSamplerOptions o;
    o.ik_seed_spread = bad;
    EXPECT_THROW(check_layout(2, o), std::invalid_argument);
    EXPECT_THROW(sample_task(m, 2, false, 1, o), std::invalid_argument);
  }
}

namespace {
TaskSamplerOptions workcell(const std::string& layout, double spacing = 0.8, int rows = 0, int columns = 0) {
  TaskSamplerOptions o;
  o.layout = layout;
  o.spacing = spacing;
  o.rows = rows;
  o.columns = columns;
  return o;
}

// Distances from each base to its nearest other base.
std::vector<double> nearest_distances(const std::vector<Pose>& bases) {
  std::vector<double> out;
  for (size_t i = 0; i < bases.size(); ++i) {
    double best = 1e9;
    for (size_t j = 0; j < bases.size(); ++j) {
      if (j != i) best = std::min(best, (bases[i].head<3>() - bases[j].head<3>()).norm());
    }
    out.push_back(best);
  }
  return out;
}
}  // namespace

TEST(TaskSampler, WorkcellLayoutsPlaceNeighboursOneSpacingApartAroundTheOrigin) {
  for (const std::string layout : {"line", "rows", "grid", "ring"}) {
    for (int n : {2, 7, 16, 64}) {
      const std::vector<Pose> bases = workcell_layout(n, workcell(layout, 0.9));
      ASSERT_EQ(static_cast<int>(bases.size()), n) << layout;
      Vec3 centre = Vec3::Zero();
      for (const Pose& p : bases) {
        centre += p.head<3>() / n;
        EXPECT_DOUBLE_EQ(p[2], 0.0);
        EXPECT_NEAR(p.tail<4>().norm(), 1.0, 1e-12);
      }
      EXPECT_LT(centre.norm(), layout == "grid" || layout == "rows" ? 0.9 : 1e-9) << layout << " " << n;
      for (double d : nearest_distances(bases)) EXPECT_NEAR(d, 0.9, 1e-9) << layout << " " << n;
    }
  }
  // A line is one row along x; facing rows alternate their yaw; a ring's bases face its centre.
  const std::vector<Pose> line = workcell_layout(5, workcell("line"));
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(line[i][0], (i - 2) * 0.8, 1e-12);
  const std::vector<Pose> rows = workcell_layout(6, workcell("rows"));
  EXPECT_NEAR(rows[0][6] * rows[0][6] - rows[0][5] * rows[0][5], std::cos(M_PI / 2), 1e-12);
  EXPECT_LT(rows[0][1], rows[5][1]);
  EXPECT_NEAR(rows[0][5], -rows[5][5], 1e-12);
  for (const Pose& p : workcell_layout(12, workcell("ring"))) {
    const double yaw = 2 * std::atan2(p[5], p[6]);
    const Vec3 facing(std::cos(yaw), std::sin(yaw), 0);
    EXPECT_NEAR(facing.dot(-p.head<3>().normalized()), 1.0, 1e-9);
  }
}

TEST(TaskSampler, WorkcellTasksAreCollisionFreeWithTargetsInTheSharedSpace) {
  const ArmModel& m = ArmModel::ur5();
  for (const std::string layout : {"line", "grid"}) {
    TaskSamplerOptions o = workcell(layout);
    const Task t = sample_task(m, 16, false, task_seed(3, 1), o);
    ASSERT_TRUE(t.valid) << layout;
    const std::vector<Pose> bases = workcell_layout(16, o);
    for (int i = 0; i < 16; ++i) EXPECT_EQ(t.base_poses[i], bases[i]);
    const Team team(m, t.base_poses);
    auto checker = make_collision_checker(team, "native");
    EXPECT_FALSE(checker->in_collision(t.start)) << layout;
    EXPECT_FALSE(checker->in_collision(t.goal)) << layout;
    for (int i = 0; i < 16; ++i) {
      // Every target lies within the workspace radius of another base: the space two arms share.
      double nearest_other = 1e9;
      for (int j = 0; j < 16; ++j) {
        if (j != i) nearest_other = std::min(nearest_other, (t.target_poses[i].head<3>() - bases[j].head<3>()).norm());
      }
      EXPECT_LT(nearest_other, o.workspace_radius) << layout << " arm " << i;
      EXPECT_LT((t.target_poses[i].head<3>() - bases[i].head<3>()).norm(), o.workspace_radius + 0.2);
    }
    EXPECT_GT(t.difficulty, 0.3);
  }
  // Without the shared-space rule the targets spread over each arm's own workspace.
  TaskSamplerOptions own = workcell("line", 1.6);
  own.shared_targets = false;
  int outside = 0;
  for (std::uint64_t s = 0; s < 4; ++s) {
    const Task t = sample_task(m, 8, false, task_seed(4, s), own);
    ASSERT_TRUE(t.valid);
    for (int i = 0; i < 8; ++i) {
      double nearest_other = 1e9;
      for (int j = 0; j < 8; ++j) {
        if (j != i) nearest_other = std::min(nearest_other, (t.target_poses[i].head<3>() - t.base_poses[j].head<3>()).norm());
      }
      outside += nearest_other > own.workspace_radius;
    }
  }
  EXPECT_GT(outside, 4);
}

TEST(TaskSampler, LayoutsThatCannotHoldTheArmsAreRefusedBeforeSampling) {
  const auto message = [](int n, const TaskSamplerOptions& o) {
    try {
      check_layout(n, o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(4, workcell("line", 0.2)).find("below the 0.3 m"), std::string::npos);
  EXPECT_NE(message(8, workcell("grid", 0.8, 2, 3)).find("holds 6 arms, not 8"), std::string::npos);
  EXPECT_NE(message(9, workcell("rows", 0.8, 2, 4)).find("holds 8 arms, not 9"), std::string::npos);
  EXPECT_NE(message(5, workcell("line", 0.8, 0, 4)).find("holds 4 arms, not 5"), std::string::npos);
  EXPECT_NE(message(5, workcell("line", 0.8, 2)).find("one row"), std::string::npos);
  EXPECT_NE(message(5, workcell("ring", 0.8, 1)).find("no rows or columns"), std::string::npos);
  EXPECT_NE(message(5, workcell("hexagon")).find("unknown layout 'hexagon'"), std::string::npos);
  TaskSamplerOptions random;
  random.columns = 3;
  EXPECT_NE(message(5, random).find("random layout takes no rows"), std::string::npos);
  EXPECT_EQ(message(64, workcell("grid", 0.3)), "");
  EXPECT_EQ(message(8, workcell("grid", 0.8, 2, 4)), "");
  // sample_tasks refuses before it starts, for any arm count of the range.
  EXPECT_THROW(sample_tasks(ArmModel::ur5(), 0, 4, 4, 9, false, 1, 1, workcell("rows", 0.8, 2, 4)),
               std::invalid_argument);
  EXPECT_THROW(sample_task(ArmModel::ur5(), 3, false, 1, workcell("line", 0.1)), std::invalid_argument);
}
