// Clearance between arms: the grown model, the clearance checker, and the planner and expert
// that keep a gap between arms.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "armada/collision/collision_checker.hpp"
#include "armada/planning/birrt.hpp"
#include "armada/planning/expert.hpp"
#include "env_test_util.hpp"

using namespace armada;
using armada::test::base_at;
using armada::test::same;

namespace {
// The base offset along x at which two arms at home touch under the exact geometry.
double contact_offset() {
  const JointVector home = ArmModel::ur5().home();
  double lo = 0.3, hi = 1.5;
  for (int i = 0; i < 50; ++i) {
    const double mid = 0.5 * (lo + hi);
    auto c = make_collision_checker(Team({base_at(0, 0), base_at(mid, 0)}), "native");
    (c->in_collision(same(2, home)) ? lo : hi) = mid;
  }
  return hi;
}
}  // namespace

TEST(InflatedModel, GrowsEveryBodyAndCanLeaveOnlyArmPairs) {
  const ArmModel& m = ArmModel::ur5();
  const ArmModel g = m.inflated(0.01);
  ASSERT_EQ(g.capsules().size(), m.capsules().size());
  for (size_t i = 0; i < m.capsules().size(); ++i) EXPECT_DOUBLE_EQ(g.capsules()[i].radius, m.capsules()[i].radius + 0.01);
  ASSERT_EQ(g.convexes().size(), m.convexes().size());
  for (size_t i = 0; i < m.convexes().size(); ++i) {
    EXPECT_DOUBLE_EQ(g.convexes()[i].margin, m.convexes()[i].margin + 0.01);
    EXPECT_NEAR(g.convexes()[i].bound_radius, m.convexes()[i].bound_radius + 0.01, 1e-12);
  }
  EXPECT_EQ(g.self_collision_pairs(), m.self_collision_pairs());
  EXPECT_GT(g.reach(), m.reach());

  const ArmModel arms = m.inflated(0.01, true);
  EXPECT_TRUE(arms.self_collision_pairs().empty());
  EXPECT_EQ(arms.ground_excluded().size(), arms.frames().size());
  // A folded elbow (self collision) and an arm in the floor are free for it.
  Pose up = base_at(0, 0);
  up[2] = 2.0;
  JointVector folded = m.home();
  folded[2] = 3.1;
  EXPECT_TRUE(make_collision_checker(Team(m, {up}), "native")->in_collision(same(1, folded)));
  EXPECT_FALSE(make_collision_checker(Team(arms, {up}), "native")->in_collision(same(1, folded)));
  JointVector floor;
  floor << 0, 0, M_PI / 2, 0, 0, 0;
  EXPECT_FALSE(make_collision_checker(Team(arms, {base_at(0, 0)}), "native")->in_collision(same(1, floor)));

  EXPECT_THROW(m.inflated(-0.01), std::invalid_argument);
  EXPECT_THROW(m.inflated(std::nan("")), std::invalid_argument);
}

TEST(ClearanceChecker, ArmsCloserThanTheClearanceCollide) {
  const JointVector home = ArmModel::ur5().home();
  const double x0 = contact_offset();
  // Bases 4 cm farther apart than contact: the exact gap is about 4 cm.
  const Team team({base_at(0, 0), base_at(x0 + 0.04, 0)});
  auto exact = make_collision_checker(team, "native");
  ASSERT_FALSE(exact->in_collision(same(2, home)));
  // The exact gap between the two arms (self distances at home are larger: bisect clearance).
  double lo = 0, hi = 0.2;
  ASSERT_TRUE(make_clearance_checker(team, hi)->in_collision(same(2, home)));
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (make_clearance_checker(team, mid)->in_collision(same(2, home)) ? hi : lo) = mid;
  }
  // Sliding along x opens the gap by the offset: between 0 and 4 cm plus a little.
  EXPECT_GT(lo, 0.02);
  EXPECT_LE(lo, 0.0401);
  auto near = make_clearance_checker(team, lo + 0.002);
  auto clear = make_clearance_checker(team, lo - 0.002);
  EXPECT_STREQ(near->backend(), "clearance");
  EXPECT_TRUE(near->in_collision(same(2, home)));
  EXPECT_FALSE(clear->in_collision(same(2, home)));
  std::vector<char> flags;
  EXPECT_TRUE(near->colliding_arms(same(2, home), flags));
  EXPECT_EQ(flags, (std::vector<char>{1, 1}));
  EXPECT_LE(near->min_distance(same(2, home)), 0.0);
  EXPECT_NEAR(clear->min_distance(same(2, home)), 0.002, 2e-4);
  // Motion checks see it too.
  EXPECT_TRUE(near->motion_in_collision(same(2, home), same(2, home), 0.05));
  EXPECT_FALSE(clear->motion_in_collision(same(2, home), same(2, home), 0.05));
  // Counters are the exact checker's.
  const long long before = near->checks();
  near->in_collision(same(2, home));
  EXPECT_EQ(near->checks(), before + 1);
}

TEST(ClearanceChecker, SelfAndGroundVerdictsStayExact) {
  // One arm has no arm pairs: a clearance of half a metre changes no verdict.
  const Team team({base_at(0, 0)});
  auto exact = make_collision_checker(team, "native");
  auto clear = make_clearance_checker(team, 0.5);
  std::mt19937_64 rng(5);
  const ArmModel& m = team.model();
  int colliding = 0;
  for (int i = 0; i < 2000; ++i) {
    JointVector q;
    for (int k = 0; k < kDof; ++k) q[k] = std::uniform_real_distribution<double>(m.lower()[k], m.upper()[k])(rng);
    const bool hit = exact->in_collision(same(1, q));
    colliding += hit;
    EXPECT_EQ(clear->in_collision(same(1, q)), hit) << "sample " << i;
  }
  EXPECT_GT(colliding, 100);
  EXPECT_LT(colliding, 1900);
}

TEST(ClearanceChecker, ZeroIsTheExactCheckerAndBadClearancesThrow) {
  const Team team({base_at(0, 0), base_at(1.0, 0)});
  EXPECT_STREQ(make_clearance_checker(team, 0.0)->backend(), "native");
  EXPECT_THROW(make_clearance_checker(team, -0.01), std::invalid_argument);
  EXPECT_THROW(make_clearance_checker(team, INFINITY), std::invalid_argument);
  BiRRTOptions o;
  o.clearance = -1;
  EXPECT_THROW(make_birrt(team, o), std::invalid_argument);
}

TEST(ClearancePlanning, PathsKeepTheGapAndTheExpertFallsBackWhereTheyCannot) {
  const int n = 16;
  const TaskList tasks(sample_tasks(ArmModel::ur5(), 0, n, 3, 4, false, 77, 2));
  std::vector<std::uint64_t> keys(n);
  for (int i = 0; i < n; ++i) keys[i] = i;
  ExpertOptions plain, clear;
  plain.birrt.shortcut = clear.birrt.shortcut = true;
  clear.birrt.clearance = 0.05;
  const auto exact_demos = plan_experts(tasks, keys, EnvConfig{}, plain, 2);
  const auto clear_demos = plan_experts(tasks, keys, EnvConfig{}, clear, 2);
  int cleared = 0, fell_back = 0;
  for (int i = 0; i < n; ++i) {
    const ExpertDemo& d = clear_demos[i];
    EXPECT_FALSE(exact_demos[i].cleared);
    // The fallback keeps every task the exact planner solves solvable.
    EXPECT_EQ(d.plan.success, exact_demos[i].plan.success) << "task " << i;
    if (!d.plan.success) continue;
    Task t;
    tasks.get(keys[i], t);
    const int arms = d.num_arms;
    auto gap = make_clearance_checker(Team(t.base_poses), clear.birrt.clearance);
    const bool ends_clear = !gap->in_collision(t.start) && !gap->in_collision(t.goal);
    if (d.cleared) {
      ++cleared;
      // Every edge of the path keeps the gap at the planner's resolution.
      for (int k = 0; k + 1 < d.plan.waypoints; ++k) {
        const Eigen::Map<const TeamConfiguration> a(d.plan.path.data() + static_cast<size_t>(k) * arms * kDof, arms, kDof);
        const Eigen::Map<const TeamConfiguration> b(d.plan.path.data() + static_cast<size_t>(k + 1) * arms * kDof, arms,
                                                    kDof);
        EXPECT_FALSE(gap->motion_in_collision(a, b, clear.birrt.resolution)) << "task " << i << " edge " << k;
      }
    } else {
      ++fell_back;
    }
    if (!ends_clear) {
      EXPECT_FALSE(d.cleared) << "task " << i;
    }
    EXPECT_TRUE(d.reached) << "task " << i;
  }
  EXPECT_GT(cleared, 0);
  EXPECT_GT(fell_back, 0);
}
