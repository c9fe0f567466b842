// Forward kinematics vectorized across arms agrees with the per-arm forward_kinematics (every
// capsule's world end points, so every frame that carries one), for teams that fill one
// block, part of one, and several (padding lanes included).
#include "collision/team_kinematics.hpp"

#include <gtest/gtest.h>

#include <random>

#include "armada/task/task_sampler.hpp"

using namespace armada;
using armada::detail::TeamKinematics;

namespace {
std::vector<Pose> random_layout(int n, std::mt19937_64& rng) {
  std::vector<Pose> poses;
  while (!random_walk_layout(n, TaskSamplerOptions{}, rng, poses)) {
  }
  return poses;
}
}  // namespace

class TeamKinematicsSizes : public ::testing::TestWithParam<int> {};

TEST_P(TeamKinematicsSizes, CapsulesMatchPerArmKinematics) {
  const int n = GetParam();
  std::mt19937_64 rng(100 + n);
  const Team team(random_layout(n, rng));
  const ArmModel& m = team.model();
  TeamKinematics kin(team);
  std::vector<double, Eigen::aligned_allocator<double>> caps(kin.capsule_doubles());
  ArmData data(m);
  // Joint angles over the whole limit range, including a few beyond the fast sincos range.
  std::uniform_real_distribution<double> u(-6.3, 6.3);
  for (int trial = 0; trial < 50; ++trial) {
    TeamConfiguration Q(n, kDof);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < kDof; ++j) Q(i, j) = u(rng);
    }
    if (trial == 0) Q(n - 1, 2) = 2e5;
    kin.compute(Q, caps.data());
    for (int arm = 0; arm < n; ++arm) {
      forward_kinematics(m, team.base(arm), Q.row(arm).transpose(), data);
      for (int c = 0; c < static_cast<int>(m.capsules().size()); ++c) {
        const CapsuleSpec& cap = m.capsules()[c];
        const Vec3 a = data.frames[cap.frame].apply(cap.a), b = data.frames[cap.frame].apply(cap.b);
        const double* x = caps.data() + kin.capsule_index(arm, c);
        for (int k = 0; k < 3; ++k) {
          ASSERT_NEAR(x[k * TeamKinematics::kLanes], a[k], 1e-12) << "arm " << arm << " capsule " << c;
          ASSERT_NEAR(x[(3 + k) * TeamKinematics::kLanes], b[k], 1e-12) << "arm " << arm << " capsule " << c;
        }
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Arms, TeamKinematicsSizes, ::testing::Values(1, 3, 8, 9, 17));

TEST(TeamKinematics, RejectsAConfigurationOfTheWrongSize) {
  std::mt19937_64 rng(1);
  const Team team(random_layout(2, rng));
  TeamKinematics kin(team);
  std::vector<double, Eigen::aligned_allocator<double>> caps(kin.capsule_doubles());
  EXPECT_THROW(kin.compute(TeamConfiguration::Zero(3, kDof), caps.data()), std::invalid_argument);
}
