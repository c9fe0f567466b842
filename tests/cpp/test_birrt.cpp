#include "armada/planning/birrt.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

#include "armada/planning/expert.hpp"
#include "env_test_util.hpp"

using namespace armada;
using armada::test::at_home;
using armada::test::base_at;

namespace {

class BiRRTBackends : public ::testing::TestWithParam<std::string> {};

// Tasks whose straight edge collides, so the trees must grow.
std::vector<Task> blocked_tasks(int arms, int count) {
  std::vector<Task> out;
  for (std::uint64_t s = 0; out.size() < static_cast<size_t>(count) && s < 500; ++s) {
    Task t = sample_task(ArmModel::ur5(), arms, false, task_seed(21, s));
    auto checker = make_collision_checker(Team(t.base_poses));
    if (t.valid && checker->motion_in_collision(t.start, t.goal, 0.05)) out.push_back(t);
  }
  return out;
}

TeamConfiguration waypoint(const PlanResult& r, int k, int arms) {
  return Eigen::Map<const TeamConfiguration>(r.path.data() + static_cast<size_t>(k) * arms * kDof, arms, kDof);
}

}  // namespace

TEST_P(BiRRTBackends, PathsRunExactlyFromStartToGoalOverCollisionFreeEdges) {
  const auto tasks = blocked_tasks(3, 6);
  ASSERT_EQ(tasks.size(), 6u);
  int solved = 0;
  for (const Task& t : tasks) {
    const Team team(t.base_poses);
    BiRRTOptions o;
    o.seed = 5;
    auto planner = make_birrt(team, o, GetParam());
    const PlanResult r = planner->plan(t.start, t.goal);
    if (!r.success) {
      EXPECT_EQ(r.status, "iteration limit");
      continue;
    }
    ++solved;
    EXPECT_EQ(r.status, "solved");
    ASSERT_GE(r.waypoints, 3);  // the direct edge collides
    EXPECT_EQ(waypoint(r, 0, 3), t.start);
    EXPECT_EQ(waypoint(r, r.waypoints - 1, 3), t.goal);
    auto checker = make_collision_checker(team);
    for (int k = 0; k + 1 < r.waypoints; ++k) {
      EXPECT_FALSE(checker->motion_in_collision(waypoint(r, k, 3), waypoint(r, k + 1, 3), 0.05)) << "edge " << k;
    }
    EXPECT_GT(r.iterations, 0);
    EXPECT_GT(r.collision_checks, 0);
    EXPECT_GT(r.path_length, 0);
    EXPECT_EQ(r.path_length, r.raw_path_length);
  }
  EXPECT_GE(solved, 5);
}

TEST_P(BiRRTBackends, ADirectEdgeIsReturnedWithoutGrowingTrees) {
  const Team team({base_at(0, 0)});
  TeamConfiguration goal = at_home(1);
  goal(0, 0) += 0.5;
  const PlanResult r = make_birrt(team, {}, GetParam())->plan(at_home(1), goal);
  ASSERT_TRUE(r.success);
  EXPECT_EQ(r.waypoints, 2);
  EXPECT_EQ(r.iterations, 0);
}

TEST_P(BiRRTBackends, InvalidEndsAndTheIterationCapAreReportedNotThrown) {
  const Team team({base_at(0, 0), base_at(0.05, 0)});  // overlapping bases: home collides
  const PlanResult r = make_birrt(team, {}, GetParam())->plan(at_home(2), at_home(2));
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.status, "invalid start");
  const auto tasks = blocked_tasks(4, 1);
  ASSERT_EQ(tasks.size(), 1u);
  BiRRTOptions o;
  o.max_iterations = 1;
  o.range = 0.05;
  const PlanResult capped = make_birrt(Team(tasks[0].base_poses), o, GetParam())->plan(tasks[0].start, tasks[0].goal);
  if (!capped.success) {
    EXPECT_EQ(capped.status, "iteration limit");
  }
  EXPECT_LE(capped.iterations, 1);
  EXPECT_THROW(make_birrt(team, {}, GetParam())->plan(at_home(1), at_home(2)), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Backends, BiRRTBackends, ::testing::ValuesIn(available_planner_backends()));

// Both backends: a seed fixes the plan, whatever planners ran before it, and plan_experts gives
// the same demonstrations on one thread and on two (OMPL's own generators share one process-wide
// seed in creation order; the ompl backend seeds each query's sampler itself).
TEST_P(BiRRTBackends, ASeedFixesThePlanOnAnyThreadCount) {
  const auto tasks = blocked_tasks(2, 4);
  int differ = 0;
  for (const Task& t : tasks) {
    BiRRTOptions o;
    o.seed = 9;
    const PlanResult a = make_birrt(Team(t.base_poses), o, GetParam())->plan(t.start, t.goal);
    make_birrt(Team(t.base_poses), o, GetParam())->plan(t.start, t.goal);  // history must not matter
    const PlanResult b = make_birrt(Team(t.base_poses), o, GetParam())->plan(t.start, t.goal);
    EXPECT_EQ(a.path, b.path);
    EXPECT_EQ(a.iterations, b.iterations);
    o.seed = 10;
    differ += make_birrt(Team(t.base_poses), o, GetParam())->plan(t.start, t.goal).path != a.path;
  }
  EXPECT_GE(differ, 2) << "another seed gives other paths";
  auto list = std::make_shared<TaskList>(sample_tasks(ArmModel::ur5(), 0, 24, 2, 4, false, 17, 2));
  std::vector<std::uint64_t> keys(24);
  for (size_t i = 0; i < keys.size(); ++i) keys[i] = i;
  ExpertOptions e;
  e.backend = GetParam();
  e.birrt.seed = 4;
  const auto one = plan_experts(*list, keys, EnvConfig{}, e, 1);
  const auto two = plan_experts(*list, keys, EnvConfig{}, e, 2);
  for (size_t i = 0; i < keys.size(); ++i) {
    EXPECT_EQ(one[i].plan.path, two[i].plan.path) << "task " << i;
    EXPECT_EQ(one[i].actions, two[i].actions) << "task " << i;
  }
}

TEST(BiRRT, TheNativePlannerIsDeterministicForASeed) {
  const auto tasks = blocked_tasks(2, 3);
  for (const Task& t : tasks) {
    BiRRTOptions o;
    o.seed = 9;
    const PlanResult a = make_birrt(Team(t.base_poses), o)->plan(t.start, t.goal);
    const PlanResult b = make_birrt(Team(t.base_poses), o)->plan(t.start, t.goal);
    EXPECT_EQ(a.path, b.path);
    EXPECT_EQ(a.iterations, b.iterations);
  }
}

TEST(BiRRT, ShortcuttingKeepsTheEndsAndNeverLengthensThePath) {
  const auto tasks = blocked_tasks(2, 4);
  for (const Task& t : tasks) {
    BiRRTOptions o;
    o.shortcut = true;
    o.range = 0.3;
    const Team team(t.base_poses);
    const PlanResult r = make_birrt(team, o)->plan(t.start, t.goal);
    if (!r.success) continue;
    EXPECT_LE(r.path_length, r.raw_path_length + 1e-12);
    EXPECT_EQ(waypoint(r, 0, 2), t.start);
    EXPECT_EQ(waypoint(r, r.waypoints - 1, 2), t.goal);
    auto checker = make_collision_checker(team);
    for (int k = 0; k + 1 < r.waypoints; ++k) {
      EXPECT_FALSE(checker->motion_in_collision(waypoint(r, k, 2), waypoint(r, k + 1, 2), 0.05));
    }
  }
}

TEST(BiRRT, BadOptionsAndBackendsAreRejected) {
  const Team team({base_at(0, 0)});
  BiRRTOptions o;
  o.max_iterations = 0;
  EXPECT_THROW(make_birrt(team, o), std::invalid_argument);
  o = {};
  o.resolution = 0;
  EXPECT_THROW(make_birrt(team, o), std::invalid_argument);
  EXPECT_THROW(make_birrt(team, {}, "prm"), std::invalid_argument);
  o = {};
  o.range = 0;  // OMPL's default range
  EXPECT_NEAR(make_birrt(team, o)->options().range, 0.2 * std::sqrt(5 * 16 * M_PI * M_PI + 4 * M_PI * M_PI), 1e-9);
}

// attempts > 1 returns the shortest of several searches: never longer than the first search of
// the same stream, shorter on some blocked tasks, with every search's work counted.
TEST(BiRRT, AttemptsReturnTheShortestOfSeveralSearches) {
  const auto tasks = blocked_tasks(2, 8);
  ASSERT_EQ(tasks.size(), 8u);
  int shorter = 0;
  for (const Task& t : tasks) {
    const Team team(t.base_poses);
    BiRRTOptions o;
    o.seed = 9;
    o.shortcut = true;
    const PlanResult one = make_birrt(team, o)->plan(t.start, t.goal);
    o.attempts = 4;
    auto planner = make_birrt(team, o);
    EXPECT_EQ(planner->options().attempts, 4);
    const PlanResult best = planner->plan(t.start, t.goal);
    if (!one.success) continue;
    ASSERT_TRUE(best.success);
    EXPECT_LE(best.path_length, one.path_length + 1e-12);
    EXPECT_GT(best.iterations, one.iterations) << "four searches drew more samples than the first";
    EXPECT_GT(best.collision_checks, one.collision_checks);
    shorter += best.path_length < one.path_length - 1e-9;
  }
  EXPECT_GE(shorter, 2);
  // A direct edge ends the searches at once.
  const Team team({base_at(0, 0)});
  BiRRTOptions o;
  o.attempts = 5;
  const PlanResult direct = make_birrt(team, o)->plan(at_home(1), at_home(1));
  EXPECT_TRUE(direct.success);
  EXPECT_LE(direct.waypoints, 2);
  o.attempts = 0;
  EXPECT_THROW(make_birrt(team, o), std::invalid_argument);
}

TEST_P(BiRRTBackends, ThePlannersCheckerIsTheOneItPlansWith) {
  // checker() is the planner's own: its counter grows by the plan's collision checks, it is the
  // clearance checker when a clearance is set, and it answers queries between plans.
  const auto tasks = blocked_tasks(2, 1);
  ASSERT_EQ(tasks.size(), 1u);
  const Team team(tasks[0].base_poses);
  BiRRTOptions o;
  o.seed = 4;
  auto planner = make_birrt(team, o, GetParam());
  EXPECT_STREQ(planner->checker().backend(), "native");
  const long long before = planner->checker().checks();
  const PlanResult r = planner->plan(tasks[0].start, tasks[0].goal);
  ASSERT_TRUE(r.success);
  EXPECT_EQ(planner->checker().checks() - before, r.collision_checks);
  EXPECT_FALSE(planner->checker().in_collision(tasks[0].start));
  o.clearance = 0.02;
  o.attempts = 2;
  EXPECT_STREQ(make_birrt(team, o, GetParam())->checker().backend(), "clearance");
}

TEST(BiRRT, ArmPriorityKeepsTheSearchWithTheLeastWeightedLength) {
  // With arm_priority the kept path is, of the searches one planner makes in turn, the one whose
  // sum of (1 + priority * rank) * per-arm length is least: replayed here with a one-search
  // planner on the same random stream.
  const auto tasks = blocked_tasks(2, 6);
  ASSERT_EQ(tasks.size(), 6u);
  int differs = 0;
  for (const Task& t : tasks) {
    const Team team(t.base_poses);
    BiRRTOptions o;
    o.seed = 11;
    o.shortcut = true;
    o.arm_priority = 3.0;
    auto single = make_birrt(team, o);
    std::vector<PlanResult> tries;
    for (int k = 0; k < 4; ++k) {
      tries.push_back(single->plan(t.start, t.goal));
      if (tries.back().success && tries.back().waypoints <= 2) break;
    }
    const int far = (t.goal.row(0) - t.start.row(0)).norm() >= (t.goal.row(1) - t.start.row(1)).norm() ? 0 : 1;
    auto weighted = [&](const PlanResult& r) {
      double total = 0;
      for (int arm = 0; arm < 2; ++arm) {
        double length = 0;
        for (int k = 1; k < r.waypoints; ++k) {
          length += (waypoint(r, k, 2).row(arm) - waypoint(r, k - 1, 2).row(arm)).norm();
        }
        total += (arm == far ? 4.0 : 1.0) * length;
      }
      return total;
    };
    int best = -1, shortest = -1;
    for (int k = 0; k < static_cast<int>(tries.size()); ++k) {
      if (!tries[k].success) continue;
      if (best < 0 || weighted(tries[k]) < weighted(tries[best])) best = k;
      if (shortest < 0 || tries[k].path_length < tries[shortest].path_length) shortest = k;
    }
    o.attempts = 4;
    const PlanResult kept = make_birrt(team, o)->plan(t.start, t.goal);
    ASSERT_EQ(kept.success, best >= 0);
    if (best < 0) continue;
    EXPECT_EQ(kept.path, tries[best].path);
    differs += best != shortest;
  }
  EXPECT_GE(differs, 1) << "the weighting should change the choice on some of these tasks";
  BiRRTOptions bad;
  bad.arm_priority = -1;
  EXPECT_THROW(make_birrt(Team({base_at(0, 0)}), bad), std::invalid_argument);
}
