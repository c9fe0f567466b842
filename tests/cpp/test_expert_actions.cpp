#include "armada/planning/expert_actions.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

#include "env_test_util.hpp"

using namespace armada;
using armada::test::at_home;
using armada::test::base_at;
using armada::test::make_task;

namespace {
std::vector<double> flat(const std::vector<TeamConfiguration>& waypoints) {
  std::vector<double> out;
  for (const auto& w : waypoints) out.insert(out.end(), w.data(), w.data() + w.size());
  return out;
}
}  // namespace

TEST(DecimatePath, DropsCollinearAndRepeatedWaypointsAndKeepsCorners) {
  const TeamConfiguration a = at_home(1);
  TeamConfiguration b = a, c = a, d = a;
  b(0, 0) += 0.2;
  c(0, 0) += 0.4;                   // collinear with a -> b
  d = c;
  d(0, 1) += 0.3;                   // a corner
  const auto out = decimate_path(flat({a, b, b, c, d}), 6, 0.01);
  ASSERT_EQ(out.size(), 3u * 6);    // a, c, d
  EXPECT_EQ(out[6], c(0, 0));
  EXPECT_EQ(out[12 + 1], d(0, 1));
  EXPECT_EQ(decimate_path(flat({a}), 6, 0.01).size(), 6u);
  EXPECT_THROW(decimate_path({1.0, 2.0}, 6, 0.01), std::invalid_argument);
}

TEST(PathToActions, ExecutionFollowsTheWaypointsExactlyWithinMaxStep) {
  const EnvModel model{EnvConfig{}};
  const TeamConfiguration a = at_home(2);
  TeamConfiguration b = a, c = a;
  b.row(0).array() += 0.6;
  c = b;
  c.row(1).array() -= 0.3;
  const std::vector<double> path = flat({a, b, c});
  const auto actions = path_to_actions(model, path, 2);
  ASSERT_FALSE(actions.empty());
  for (double x : actions) EXPECT_LE(std::abs(x), 0.5 + 1e-12);
  // Replay with the env's dynamics: every intermediate configuration lies on a segment.
  TeamConfiguration q = a, target(2, kDof);
  const int steps = static_cast<int>(actions.size() / 12);
  bool passed_b = false;
  for (int k = 0; k < steps; ++k) {
    target = q + Eigen::Map<const TeamConfiguration>(actions.data() + 12 * k, 2, kDof);
    for (int s = 0; s < model.config.substeps; ++s) joint_substep(model, q, target);
    const TeamConfiguration& from = passed_b ? b : a;
    const TeamConfiguration& to = passed_b ? c : b;
    // q = from + t (to - from) for one t in [0, 1] (plain loops: GCC 12 misreads Eigen's
    // reduction over this shape).
    double num = 0, den = 0, off = 0;
    for (int i = 0; i < 12; ++i) {
      num += (q.data()[i] - from.data()[i]) * (to.data()[i] - from.data()[i]);
      den += (to.data()[i] - from.data()[i]) * (to.data()[i] - from.data()[i]);
    }
    const double t = num / den;
    for (int i = 0; i < 12; ++i) {
      off = std::max(off, std::abs(from.data()[i] + t * (to.data()[i] - from.data()[i]) - q.data()[i]));
    }
    EXPECT_LT(off, 1e-12) << "step " << k;
    EXPECT_GE(t, -1e-12);
    EXPECT_LE(t, 1 + 1e-12);
    if ((q - b).cwiseAbs().maxCoeff() < 1e-9) passed_b = true;
  }
  EXPECT_TRUE(passed_b);
  EXPECT_LT((q - c).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(PathToActions, ExecutedThroughTheEnvTheArmsReachTheirTargets) {
  TeamConfiguration goal = at_home(1);
  goal.row(0) << -2.5, -1.2, 1.4, -1.7, -1.3, 0.8;
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0)}, at_home(1), goal));
  const auto actions = path_to_actions(env.model(), flat({at_home(1), goal}), 1);
  StepOutcome out;
  for (size_t k = 0; k < actions.size() / 6 && !out.terminated; ++k) {
    out = env.step(Eigen::Map<const TeamConfiguration>(actions.data() + 6 * k, 1, kDof));
  }
  EXPECT_TRUE(out.success);
}

TEST(PathToActions, AStepThatWouldHitTheVelocityLimitIsRejected) {
  const EnvModel model{EnvConfig{}};
  ExpertActionOptions o;
  o.max_step = 0.9;  // 0.02 * 0.9 > 3.15 / 240
  EXPECT_THROW(path_to_actions(model, flat({at_home(1), at_home(1)}), 1, o), std::invalid_argument);
  o.max_step = 0.0;
  EXPECT_THROW(path_to_actions(model, flat({at_home(1)}), 1, o), std::invalid_argument);
}
