// Behaviour every backend shares: verdict cases by construction and the motion check.
#include "armada/collision/collision_checker.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "collision/backends.hpp"
#include "env_test_util.hpp"

using namespace armada;
using armada::test::same;

namespace {
Pose at(double x, double y, double yaw = 0.0, double z = 0.0) {
  Pose p;
  p << x, y, z, 0, 0, std::sin(yaw / 2), std::cos(yaw / 2);
  return p;
}

class EveryBackend : public ::testing::TestWithParam<std::string> {};
// The backend with the same collision model as `backend`: "native" for the exact geometry
// ("native", "exact"), "capsules" for the capsule model ("capsules", "fcl", "bullet").
std::string same_model(const std::string& backend) {
  return backend == "native" || backend == "exact" ? "native" : "capsules";
}
}  // namespace

TEST_P(EveryBackend, HomeIsFreeForOneArm) {
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  const auto Q = same(1, ArmModel::ur5().home());
  EXPECT_FALSE(c->in_collision(Q));
  EXPECT_GT(c->min_distance(Q), 0.0);
}

TEST_P(EveryBackend, SeparatedArmsDoNotCollideAndOverlappingOnesDo) {
  const JointVector home = ArmModel::ur5().home();
  auto far = make_collision_checker(Team({at(0, 0), at(1.6, 0)}), GetParam());
  EXPECT_FALSE(far->in_collision(same(2, home)));
  // The same two arms with coincident bases overlap everywhere.
  auto near = make_collision_checker(Team({at(0, 0), at(0.05, 0, 0.3)}), GetParam());
  EXPECT_TRUE(near->in_collision(same(2, home)));
  std::vector<char> flags;
  EXPECT_TRUE(near->colliding_arms(same(2, home), flags));
  EXPECT_EQ(flags, (std::vector<char>{1, 1}));
  EXPECT_LE(near->min_distance(same(2, home)), 0.0);
}

TEST_P(EveryBackend, TouchingIsDecidedAtTheContactDistance) {
  // Slide arm 1 toward arm 0 along x; find the contact offset with the native distance and
  // check the backend's verdict just either side of it.
  const JointVector home = ArmModel::ur5().home();
  auto distance_at = [&](double x) {
    auto c = make_collision_checker(Team({at(0, 0), at(x, 0)}), same_model(GetParam()));
    return c->min_distance(same(2, home));
  };
  double lo = 0.3, hi = 1.5;  // colliding at lo, free at hi
  ASSERT_LT(distance_at(lo), 0.0);
  ASSERT_GT(distance_at(hi), 0.0);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (distance_at(mid) < 0 ? lo : hi) = mid;
  }
  auto touching = make_collision_checker(Team({at(0, 0), at(lo - 1e-4, 0)}), GetParam());
  auto apart = make_collision_checker(Team({at(0, 0), at(hi + 1e-4, 0)}), GetParam());
  EXPECT_TRUE(touching->in_collision(same(2, home)));
  EXPECT_FALSE(apart->in_collision(same(2, home)));
  EXPECT_NEAR(apart->min_distance(same(2, home)), 1e-4, 2e-5);
}

TEST_P(EveryBackend, FoldedElbowIsSelfCollision) {
  // Elbow folded fully back: the wrist links land on the upper arm and shoulder. The base is
  // raised so the ground cannot be the cause.
  auto c = make_collision_checker(Team({at(0, 0, 0, 2.0)}), GetParam());
  JointVector q = ArmModel::ur5().home();
  q[2] = 3.1;
  EXPECT_TRUE(c->in_collision(same(1, q)));
  std::vector<char> flags;
  c->colliding_arms(same(1, q), flags);
  EXPECT_EQ(flags[0], 1);
}

TEST_P(EveryBackend, ArmReachingBelowTheTableHitsTheGround) {
  // Upper arm horizontal, elbow bent down by pi/2: the forearm points at the floor.
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  JointVector q;
  q << 0, 0, M_PI / 2, 0, 0, 0;
  EXPECT_TRUE(c->in_collision(same(1, q)));
  // The same configuration on a base 1 m up is free under the exact geometry: it was the
  // ground. (The conservative capsule model also finds the forearm and wrist_2 capsules in
  // contact there, less deep than the ground contact.)
  auto raised = make_collision_checker(Team({at(0, 0, 0, 1.0)}), GetParam());
  if (same_model(GetParam()) == "native") {
    EXPECT_FALSE(raised->in_collision(same(1, q)));
    EXPECT_GT(raised->min_distance(same(1, q)), 0.0);
  } else {
    EXPECT_GT(raised->min_distance(same(1, q)), c->min_distance(same(1, q)));
  }
}

TEST_P(EveryBackend, MotionCheckFindsACollisionInsideAnEdge) {
  // Two arms facing each other 1.2 m apart, reaching forward; both pan from -0.8 to +0.8 rad.
  // The ends are free, and half way (pan 0) the arms meet.
  auto c = make_collision_checker(Team({at(0, 0), at(1.2, 0, M_PI)}), GetParam());
  JointVector q = ArmModel::ur5().home();
  q[1] = -1.0;
  q[2] = 0.5;
  JointVector a = q, b = q, mid = q;
  a[0] = -0.8;
  b[0] = 0.8;
  mid[0] = 0.0;
  ASSERT_FALSE(c->in_collision(same(2, a)));
  ASSERT_FALSE(c->in_collision(same(2, b)));
  ASSERT_TRUE(c->in_collision(same(2, mid)));
  const long long before = c->checks();
  EXPECT_TRUE(c->motion_in_collision(same(2, a), same(2, b), 0.05));
  EXPECT_GT(c->checks(), before);
  // A coarse resolution that steps over the colliding stretch misses it, as specified.
  EXPECT_FALSE(c->motion_in_collision(same(2, a), same(2, b), 1.6));
}

TEST_P(EveryBackend, AConfigurationForAnotherTeamSizeIsRejected) {
  auto c = make_collision_checker(Team({at(0, 0), at(1.0, 0)}), GetParam());
  const JointVector home = ArmModel::ur5().home();
  std::vector<char> flags;
  for (int n : {1, 3, 9}) {
    EXPECT_THROW(c->in_collision(same(n, home)), std::invalid_argument) << n;
    EXPECT_THROW(c->colliding_arms(same(n, home), flags), std::invalid_argument) << n;
    EXPECT_THROW(c->min_distance(same(n, home)), std::invalid_argument) << n;
    EXPECT_THROW(c->motion_in_collision(same(2, home), same(n, home)), std::invalid_argument) << n;
  }
  EXPECT_FALSE(c->in_collision(same(2, home)));
}

TEST_P(EveryBackend, MotionBetweenFreeNearbyConfigurationsIsFree) {
  auto c = make_collision_checker(Team({at(0, 0)}), GetParam());
  JointVector a = ArmModel::ur5().home(), b = a;
  b[0] += 0.3;
  EXPECT_FALSE(c->motion_in_collision(same(1, a), same(1, b), 0.05));
  EXPECT_THROW(c->motion_in_collision(same(1, a), same(1, b), 0.0), std::invalid_argument);
}

// arm_distance is the arms' separation from each other alone: +inf for one arm; at random
// configurations of three arms it is the smallest of the two-arm teams', never below
// min_distance, equal to it where the arms are nearer each other than to themselves or the
// ground, and the same (to the backends' GJK tolerance) as the native checker of the same model.
TEST_P(EveryBackend, ArmDistanceIsTheArmsSeparationAlone) {
  const ArmModel& m = ArmModel::ur5();
  auto one = make_collision_checker(Team({at(0, 0)}), GetParam());
  EXPECT_EQ(one->arm_distance(same(1, m.home())), std::numeric_limits<double>::infinity());
  const std::vector<Pose> bases{at(0, 0), at(0.7, 0, 1.0), at(0.3, 0.6, -2.0)};
  auto team = make_collision_checker(Team(bases), GetParam());
  auto reference = make_collision_checker(Team(bases), same_model(GetParam()));
  std::vector<std::unique_ptr<CollisionChecker>> pairs, alone;
  const std::vector<std::pair<int, int>> which{{0, 1}, {0, 2}, {1, 2}};
  for (auto [p, q] : which) pairs.push_back(make_collision_checker(Team({bases[p], bases[q]}), GetParam()));
  for (const Pose& b : bases) alone.push_back(make_collision_checker(Team({b}), GetParam()));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  int arms_nearest = 0, touching = 0;
  for (int t = 0; t < 300; ++t) {
    TeamConfiguration Q(3, kDof);
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < kDof; ++k) Q(i, k) = m.lower()[k] + u(rng) * (m.upper()[k] - m.lower()[k]);
    }
    const double d = team->arm_distance(Q), all = team->min_distance(Q);
    double by_pairs = std::numeric_limits<double>::infinity(), own = by_pairs;
    for (size_t k = 0; k < which.size(); ++k) {
      TeamConfiguration P(2, kDof);
      P.row(0) = Q.row(which[k].first);
      P.row(1) = Q.row(which[k].second);
      by_pairs = std::min(by_pairs, pairs[k]->arm_distance(P));
    }
    for (int i = 0; i < 3; ++i) own = std::min(own, alone[i]->min_distance(Q.row(i)));
    EXPECT_NEAR(d, by_pairs, 1e-9) << t;
    EXPECT_GE(d, all - 1e-9) << t;
    // Capped: the same distance to the bit at or below the cap, something above it elsewhere.
    for (double cap : {-0.05, 0.0, 0.02, 0.1, 0.4}) {
      const double capped = team->arm_distance_within(Q, cap);
      if (d <= cap) {
        EXPECT_EQ(capped, d) << t << " cap " << cap;
      } else {
        EXPECT_GT(capped, cap) << t << " cap " << cap;
      }
    }
    if (d < own - 1e-6) {
      EXPECT_NEAR(d, all, 1e-9) << t;
      ++arms_nearest;
    }
    if (d <= 0) {
      EXPECT_TRUE(team->in_collision(Q)) << t;
      ++touching;
    } else {
      EXPECT_NEAR(d, reference->arm_distance(Q), 2e-5) << t;
    }
  }
  EXPECT_GT(arms_nearest, 0);  // the cases are not all of one kind
  EXPECT_GT(touching, 0);
  EXPECT_LT(arms_nearest, 300);
}

// A clearance checker's arm_distance is the arms' separation less the clearance.
TEST(CollisionChecker, ClearanceArmDistanceIsTheSeparationLessTheClearance) {
  const Team team({at(0, 0), at(1.0, 0)});
  auto plain = make_collision_checker(team);
  auto clear = make_clearance_checker(team, 0.02);
  const auto Q = same(2, ArmModel::ur5().home());
  const double d = plain->arm_distance(Q);
  ASSERT_GT(d, 0.03);
  EXPECT_NEAR(clear->arm_distance(Q), d - 0.02, 2e-4);
  EXPECT_EQ(clear->arm_distance_within(Q, 1.0), clear->arm_distance(Q));
  EXPECT_GT(clear->arm_distance_within(Q, 0.0), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Backends, EveryBackend, ::testing::ValuesIn(available_collision_backends()),
                         [](const auto& info) { return info.param; });

TEST(CollisionChecker, NativeCheckersInOneThreadDoNotDisturbEachOther) {
  // Native checkers share per-thread scratch buffers; interleaved queries of teams of
  // different sizes (the 9-arm one grows the buffers between the others' queries) must give
  // what each checker gives alone.
  std::mt19937_64 rng(9);
  std::vector<Team> teams;
  for (int n : {1, 9, 3}) {
    std::vector<Pose> poses;
    for (int i = 0; i < n; ++i) poses.push_back(at(0.7 * (i % 3), 0.7 * (i / 3), 0.5 * i));
    teams.emplace_back(poses);
  }
  std::uniform_real_distribution<double> u(-1.2, 1.2);
  std::vector<std::vector<TeamConfiguration>> configs(teams.size());
  for (size_t t = 0; t < teams.size(); ++t) {
    for (int k = 0; k < 40; ++k) {
      TeamConfiguration Q(teams[t].size(), kDof);
      for (int i = 0; i < Q.rows(); ++i) {
        for (int j = 0; j < kDof; ++j) Q(i, j) = ArmModel::ur5().home()[j] + u(rng);
      }
      configs[t].push_back(Q);
    }
  }
  struct Answer {
    bool hit;
    std::vector<char> flags;
    double distance;
  };
  auto ask = [](CollisionChecker& c, const TeamConfiguration& Q) {
    Answer a;
    a.hit = c.in_collision(Q);
    c.colliding_arms(Q, a.flags);
    a.distance = c.min_distance(Q);
    return a;
  };
  std::vector<std::vector<Answer>> alone(teams.size());
  for (size_t t = 0; t < teams.size(); ++t) {
    auto c = make_collision_checker(teams[t], "native");
    for (const auto& Q : configs[t]) alone[t].push_back(ask(*c, Q));
  }
  std::vector<std::unique_ptr<CollisionChecker>> checkers;
  for (const Team& team : teams) checkers.push_back(make_collision_checker(team, "native"));
  int colliding = 0;
  for (int k = 0; k < 40; ++k) {
    for (size_t t = 0; t < teams.size(); ++t) {
      const Answer a = ask(*checkers[t], configs[t][k]);
      EXPECT_EQ(a.hit, alone[t][k].hit);
      EXPECT_EQ(a.flags, alone[t][k].flags);
      EXPECT_EQ(a.distance, alone[t][k].distance);
      colliding += a.hit;
    }
  }
  EXPECT_GT(colliding, 10);
  EXPECT_LT(colliding, 110);
}

TEST(CollisionChecker, NativeMotionCheckAgreesWithCheckingEverySample) {
  // Teams of up to four arms check several samples per query; the verdict must be that of
  // checking every sample of the edge one by one, ends included or not.
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int colliding = 0, free = 0;
  for (int n : {1, 2, 3, 4, 5}) {
    std::vector<Pose> poses;
    for (int i = 0; i < n; ++i) poses.push_back(at(0.8 * i, 0.3 * (i % 2), 0.7 * i));
    const Team team(poses);
    auto batched = make_collision_checker(team, "native");
    auto single = make_collision_checker(team, "native");
    for (int k = 0; k < 60; ++k) {
      TeamConfiguration Qa(n, kDof), Qb(n, kDof);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < kDof; ++j) {
          Qa(i, j) = ArmModel::ur5().home()[j] + 0.6 * u(rng);
          Qb(i, j) = Qa(i, j) + 0.8 * u(rng);
        }
      }
      const bool check_start = k % 2 == 0;
      const double resolution = 0.05;
      const int steps = std::max(1, static_cast<int>(std::ceil((Qb - Qa).cwiseAbs().maxCoeff() / resolution)));
      bool expected = single->in_collision(Qb) || (check_start && single->in_collision(Qa));
      for (int i = 1; i < steps && !expected; ++i) {
        expected = single->in_collision(Qa + (Qb - Qa) * (static_cast<double>(i) / steps));
      }
      const long long before = batched->checks();
      EXPECT_EQ(batched->motion_in_collision(Qa, Qb, resolution, check_start), expected) << n << " arms, edge " << k;
      EXPECT_GT(batched->checks(), before);
      (expected ? colliding : free) += 1;
    }
  }
  EXPECT_GT(colliding, 30);
  EXPECT_GT(free, 30);
}

// n arms 0.8 m apart along x, alternately 0.3 m off the line and turned 0.7 rad more each.
Team zigzag_team(int n) {
  std::vector<Pose> poses;
  for (int i = 0; i < n; ++i) poses.push_back(at(0.8 * i, 0.3 * (i % 2), 0.7 * i));
  return Team(poses);
}

// `count` configurations of n arms (in_collision_batch's layout): home plus U(-scale, scale) rad.
std::vector<double> random_batch(int n, size_t count, double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-scale, scale);
  std::vector<double> Q(count * n * kDof);
  for (size_t b = 0; b < count; ++b) {
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < kDof; ++j) Q[(b * n + i) * kDof + j] = ArmModel::ur5().home()[j] + u(rng);
    }
  }
  return Q;
}

TEST(CollisionChecker, BatchedVerdictsAreThoseOfOneByOne) {
  // in_collision_batch fills the native backend's lanes with several configurations of a small
  // team; every verdict must be in_collision's, for every team size, batch length (partial
  // last batches included) and backend. in_collision_batch_with_pose (an env's substeps in one
  // query) gives in_collision_with_pose's verdicts and poses, bit for bit from 2 arms on (a lone
  // arm's own query uses the scalar kinematics: its poses agree to rounding).
  std::mt19937_64 rng(33);
  const int ee = ArmModel::ur5().end_effector();
  for (const std::string backend : {"native", "capsules", "exact"}) {
    int colliding = 0, free = 0;
    for (int n : {1, 2, 3, 4, 5}) {
      const Team team = zigzag_team(n);
      auto batched = make_collision_checker(team, backend);
      auto single = make_collision_checker(team, backend);
      EXPECT_EQ(batched->batch_width(), backend == std::string("exact") || n > 4 ? 1 : 8 / n) << backend << ", " << n;
      for (size_t count : {size_t{0}, size_t{1}, size_t{7}, size_t{40}}) {
        const std::vector<double> Q = random_batch(n, count, 1.2, rng);
        std::unique_ptr<bool[]> out(new bool[count + 1]), with_pose(new bool[count + 1]);
        out[count] = with_pose[count] = true;  // past the end: must stay untouched
        long long before = batched->checks();
        batched->in_collision_batch(Q.data(), count, out.get());
        EXPECT_EQ(batched->checks() - before, static_cast<long long>(count));
        before = batched->checks();
        std::vector<Transform> got, expected_poses;
        batched->in_collision_batch_with_pose(Q.data(), count, ee, with_pose.get(), got);
        EXPECT_EQ(batched->checks() - before, static_cast<long long>(count));
        EXPECT_TRUE(out[count] && with_pose[count]);
        ASSERT_EQ(got.size(), count * n);
        for (size_t b = 0; b < count; ++b) {
          const TeamConfiguration q = Eigen::Map<const TeamConfiguration>(Q.data() + b * n * kDof, n, kDof);
          const bool expected = single->in_collision(q);
          EXPECT_EQ(out[b], expected) << backend << ", " << n << " arms, configuration " << b << " of " << count;
          EXPECT_EQ(single->in_collision_with_pose(q, ee, expected_poses), expected);
          EXPECT_EQ(with_pose[b], expected) << backend << ", " << n << " arms, configuration " << b << " of " << count;
          for (int i = 0; i < n; ++i) {
            const Transform& g = got[b * n + i];
            if (n > 1) {
              EXPECT_TRUE(g.t == expected_poses[i].t && g.R == expected_poses[i].R) << backend << ", " << n << " arms";
            } else {
              EXPECT_LT((g.t - expected_poses[i].t).norm() + (g.R - expected_poses[i].R).norm(), 1e-12);
            }
          }
          (expected ? colliding : free) += 1;
        }
      }
    }
    EXPECT_GT(colliding, 20) << backend;
    EXPECT_GT(free, 20) << backend;
  }
  // A frame outside the model is refused.
  auto checker = make_collision_checker(zigzag_team(2), "native");
  std::vector<double> Q(2 * kDof, 0.0);
  bool out[1];
  std::vector<Transform> poses;
  EXPECT_THROW(checker->in_collision_batch_with_pose(Q.data(), 1, 99, out, poses), std::invalid_argument);
}

TEST(CollisionChecker, MovingArmVerdictsAreColliding_armsVerdictsForTheLastArm) {
  // moving_arm_collisions checks samples of the last arm against the others held still: each
  // verdict must be colliding_arms' for that arm, for every team size (the native backend's
  // copies fill one or two blocks of lanes), sample count (partial last queries included), with
  // a clearance and on the other backends; the others' contacts among themselves never count.
  std::mt19937_64 rng(34);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ArmModel& m = ArmModel::ur5();
  for (const std::string backend : {"native", "capsules", "exact"}) {
    for (double clearance : {0.0, 0.03}) {
      int colliding = 0, free = 0, others_touching = 0;
      for (int n : {1, 2, 3, 5, 9}) {
        std::vector<Pose> poses;
        for (int i = 0; i < n; ++i) poses.push_back(at(0.55 * i, 0.25 * (i % 2), 0.7 * i));
        const Team team(poses);
        auto moving = make_clearance_checker(team, clearance, backend);
        auto single = make_clearance_checker(team, clearance, backend);
        for (size_t count : {size_t{0}, size_t{1}, size_t{6}, size_t{23}}) {
          TeamConfiguration Q(n, kDof);
          for (int i = 0; i < n; ++i) {
            for (int j = 0; j < kDof; ++j) Q(i, j) = m.home()[j] + 1.2 * u(rng);
          }
          std::vector<double> samples(count * kDof);
          for (size_t i = 0; i < samples.size(); ++i) samples[i] = m.home()[static_cast<int>(i % kDof)] + 1.2 * u(rng);
          std::unique_ptr<bool[]> out(new bool[count + 1]);
          out[count] = true;  // past the end: must stay untouched
          const long long before = moving->checks();
          moving->moving_arm_collisions(Q, samples.data(), count, out.get());
          EXPECT_EQ(moving->checks() - before, static_cast<long long>(count));
          EXPECT_TRUE(out[count]);
          std::vector<char> flags;
          for (size_t b = 0; b < count; ++b) {
            TeamConfiguration q = Q;
            for (int j = 0; j < kDof; ++j) q(n - 1, j) = samples[b * kDof + j];
            single->colliding_arms(q, flags);
            const bool expected = flags[n - 1] != 0;
            EXPECT_EQ(out[b], expected) << backend << ", clearance " << clearance << ", " << n << " arms, sample " << b;
            (expected ? colliding : free) += 1;
            for (int i = 0; i + 1 < n; ++i) others_touching += flags[i] != 0 && !expected;
          }
        }
      }
      EXPECT_GT(colliding, 10) << backend;
      EXPECT_GT(free, 10) << backend;
      EXPECT_GT(others_touching, 0) << backend << ": the case where only the held arms touch went untested";
    }
  }
  auto checker = make_collision_checker(Team({at(0, 0), at(1, 0)}), "native");
  double sample[kDof] = {0, 0, 0, 0, 0, 0};
  bool verdict = false;
  EXPECT_THROW(checker->moving_arm_collisions(TeamConfiguration::Zero(3, kDof), sample, 1, &verdict),
               std::invalid_argument);
}

TEST(CollisionChecker, MovingArmRangesAndTwoPlacementsKeepEveryVerdictTheFilterReads) {
  // With a range end, each range's verdicts are exact up to its first colliding sample (later
  // ones may read free); moving_arm_collisions_twice gives two calls' verdicts, ranges alike.
  // Samples walk a random path, as a way's do, so that ranges hold several hits.
  std::mt19937_64 rng(35);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ArmModel& m = ArmModel::ur5();
  for (const std::string backend : {"native", "capsules", "exact"}) {
    for (double clearance : {0.0, 0.03}) {
      int skipped = 0, hits_checked = 0;
      for (int n : {2, 3, 5, 9}) {
        std::vector<Pose> poses;
        for (int i = 0; i < n; ++i) poses.push_back(at(0.5 * i, 0.2 * (i % 2), 0.7 * i));
        const Team team(poses);
        auto moving = make_clearance_checker(team, clearance, backend);
        auto exact = make_clearance_checker(team, clearance, backend);
        for (int trial = 0; trial < 6; ++trial) {
          const size_t count = 5 + static_cast<size_t>(trial) * 4, range_end = count / 2;
          TeamConfiguration Qa(n, kDof), Qb(n, kDof);
          for (int i = 0; i < n; ++i) {
            for (int j = 0; j < kDof; ++j) {
              Qa(i, j) = m.home()[j] + 1.2 * u(rng);
              Qb(i, j) = Qa(i, j) + 0.3 * u(rng);
            }
          }
          std::vector<double> samples(count * kDof);
          for (int j = 0; j < kDof; ++j) samples[j] = m.home()[j] + 1.2 * u(rng);
          for (size_t i = kDof; i < samples.size(); ++i) samples[i] = samples[i - kDof] + 0.15 * u(rng);
          std::vector<char> a(count), b(count), a_ranged(count), b_ranged(count), a_twice(count), b_twice(count);
          const auto call = [&](const TeamConfiguration& Q, std::vector<char>& out, size_t end) {
            std::unique_ptr<bool[]> flags(new bool[count]);
            moving->moving_arm_collisions(Q, samples.data(), count, flags.get(), end);
            for (size_t k = 0; k < count; ++k) out[k] = flags[k];
          };
          exact->moving_arm_collisions(Qa, samples.data(), count, reinterpret_cast<bool*>(a.data()));
          exact->moving_arm_collisions(Qb, samples.data(), count, reinterpret_cast<bool*>(b.data()));
          call(Qa, a_ranged, range_end);
          call(Qb, b_ranged, range_end);
          {
            std::unique_ptr<bool[]> fa(new bool[count]), fb(new bool[count]);
            const long long before = moving->checks();
            moving->moving_arm_collisions_twice(Qa, Qb, samples.data(), count, fa.get(), fb.get());
            EXPECT_EQ(moving->checks() - before, 2 * static_cast<long long>(count));
            for (size_t k = 0; k < count; ++k) a_twice[k] = fa[k], b_twice[k] = fb[k];
          }
          EXPECT_EQ(a_twice, a) << backend << ", " << n << " arms";
          EXPECT_EQ(b_twice, b) << backend << ", " << n << " arms";
          std::unique_ptr<bool[]> fa(new bool[count]), fb(new bool[count]);
          moving->moving_arm_collisions_twice(Qa, Qb, samples.data(), count, fa.get(), fb.get(), range_end);
          for (size_t k = 0; k < count; ++k) a_twice[k] = fa[k], b_twice[k] = fb[k];
          for (const auto& [ranged, reference] : {std::pair{&a_ranged, &a}, std::pair{&b_ranged, &b},
                                                  std::pair{&a_twice, &a}, std::pair{&b_twice, &b}}) {
            for (auto [from, to] : {std::pair{size_t{0}, range_end}, std::pair{range_end, count}}) {
              bool hit_before = false;
              for (size_t k = from; k < to; ++k) {
                if (!hit_before) {
                  EXPECT_EQ((*ranged)[k], (*reference)[k]) << backend << ", " << n << " arms, sample " << k;
                  hit_before = (*reference)[k] != 0;
                  hits_checked += hit_before;
                } else {
                  EXPECT_TRUE(!(*ranged)[k] || (*reference)[k]) << "a hit the exact verdict does not have";
                  skipped += (*reference)[k] && !(*ranged)[k];
                }
              }
            }
          }
        }
      }
      EXPECT_GT(hits_checked, 10) << backend;
      if (backend == "native" || backend == "capsules") {
        EXPECT_GT(skipped, 0) << backend << ": no sample was skipped";
      }
    }
  }
}

TEST(CollisionChecker, NativeClearanceCheckerInOnePassIsTheClearanceChecker) {
  // make_native_clearance_checker over the grown team answers as make_clearance_checker(...,
  // "native") over the contact team: verdicts (every query the filter and the env read) and
  // distances. Configurations are drawn wide, so that self, ground and near-arm hits all occur.
  std::mt19937_64 rng(36);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ArmModel& m = ArmModel::ur5();
  int own_hits = 0, clearance_only = 0, free = 0;
  for (double clearance : {0.01, 0.08}) {
    const auto grown = clearance_model(m, clearance);
    for (int n : {1, 2, 3, 5, 9}) {
      std::vector<Pose> poses;
      for (int i = 0; i < n; ++i) poses.push_back(at(0.55 * i, 0.2 * (i % 2), 0.7 * i));
      const Team team(poses), grown_team(*grown, poses);
      auto reference = make_clearance_checker(team, clearance, "native");
      auto contact = make_collision_checker(team, "native");
      auto fused = detail::make_native_clearance_checker(grown_team, m);
      EXPECT_STREQ(fused->backend(), "native");
      for (int trial = 0; trial < 40; ++trial) {
        TeamConfiguration Q(n, kDof), Qb(n, kDof);
        const double spread = trial % 4 == 0 ? 0.3 : trial % 2 ? 2.0 : 0.8;
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < kDof; ++j) {
            Q(i, j) = m.home()[j] + spread * u(rng);
            Qb(i, j) = Q(i, j) + 0.3 * u(rng);
          }
        }
        // Every fourth trial, from a configuration free of contact toward one where arms touch,
        // bisected to arms within the clearance of each other (but not touching).
        TeamConfiguration far = Q;
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < kDof; ++j) far(i, j) += 1.5 * u(rng);
        }
        if (n > 1 && trial % 4 == 0 && !contact->in_collision(Q) && contact->arm_distance(far) < 0) {
          TeamConfiguration lo = Q, hi = far;
          for (int step = 0; step < 30; ++step) {
            const TeamConfiguration mid = 0.5 * (lo + hi);
            const double d = contact->in_collision(mid) ? -1.0 : contact->arm_distance(mid);
            if (d > 0 && d < 0.5 * clearance) {
              lo = mid;
              break;
            }
            (d > 0 ? lo : hi) = mid;
          }
          Q = lo;
        }
        const bool hit = reference->in_collision(Q);
        EXPECT_EQ(fused->in_collision(Q), hit) << n << " arms, trial " << trial;
        const bool touches = contact->in_collision(Q);
        own_hits += touches && contact->arm_distance(Q) > 0;
        clearance_only += hit && !touches;
        free += !hit;
        std::vector<char> a, b;
        EXPECT_EQ(fused->colliding_arms(Q, a), reference->colliding_arms(Q, b));
        EXPECT_EQ(a, b) << n << " arms, trial " << trial;
        EXPECT_DOUBLE_EQ(fused->min_distance(Q), reference->min_distance(Q)) << n << " arms, trial " << trial;
        EXPECT_DOUBLE_EQ(fused->arm_distance(Q), reference->arm_distance(Q)) << n << " arms, trial " << trial;
        const double within = reference->arm_distance_within(Q, 0.05);
        if (within <= 0.05) {
          EXPECT_DOUBLE_EQ(fused->arm_distance_within(Q, 0.05), within);
        } else {
          EXPECT_GT(fused->arm_distance_within(Q, 0.05), 0.05);
        }
        EXPECT_EQ(fused->motion_in_collision(Q, Qb, 0.05, true), reference->motion_in_collision(Q, Qb, 0.05, true));
        // The moving (last) arm's samples along a random walk, against the others once and twice.
        const size_t count = 13;
        std::vector<double> samples(count * kDof);
        for (int j = 0; j < kDof; ++j) samples[j] = Q(n - 1, j);
        for (size_t i = kDof; i < samples.size(); ++i) samples[i] = samples[i - kDof] + 0.2 * u(rng);
        std::unique_ptr<bool[]> fa(new bool[count]), fb(new bool[count]), ra(new bool[count]), rb(new bool[count]);
        fused->moving_arm_collisions(Q, samples.data(), count, fa.get());
        reference->moving_arm_collisions(Q, samples.data(), count, ra.get());
        EXPECT_TRUE(std::equal(fa.get(), fa.get() + count, ra.get())) << n << " arms, trial " << trial;
        fused->moving_arm_collisions_twice(Q, Qb, samples.data(), count, fa.get(), fb.get());
        reference->moving_arm_collisions(Qb, samples.data(), count, rb.get());
        EXPECT_TRUE(std::equal(fa.get(), fa.get() + count, ra.get())) << n << " arms, trial " << trial;
        EXPECT_TRUE(std::equal(fb.get(), fb.get() + count, rb.get())) << n << " arms, trial " << trial;
      }
    }
  }
  EXPECT_GT(own_hits, 10);
  EXPECT_GT(clearance_only, 10);
  EXPECT_GT(free, 10);
}

TEST_P(EveryBackend, PoseQueryGivesTheVerdictAndTheForwardKinematics) {
  // in_collision_with_pose: in_collision's verdict, and each arm's frame pose as
  // forward_kinematics computes it (the native backend takes it from its own query).
  std::mt19937_64 rng(34);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ArmModel& model = ArmModel::ur5();
  const Team team({at(0, 0), at(0.7, 0.2, 2.5), at(-0.6, 0.5, 1.0)});
  auto c = make_collision_checker(team, GetParam());
  auto reference = make_collision_checker(team, GetParam());
  ArmData fk(model);
  std::vector<Transform> poses;
  int hits = 0;
  for (int k = 0; k < 40; ++k) {
    TeamConfiguration Q(3, kDof);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < kDof; ++j) Q(i, j) = model.home()[j] + 1.5 * u(rng);
    }
    for (int frame : {model.end_effector(), 0, static_cast<int>(model.frames().size()) - 1}) {
      const bool hit = c->in_collision_with_pose(Q, frame, poses);
      EXPECT_EQ(hit, reference->in_collision(Q));
      hits += hit;
      ASSERT_EQ(poses.size(), 3u);
      for (int i = 0; i < 3; ++i) {
        forward_kinematics(model, team.base(i), Q.row(i).transpose(), fk);
        EXPECT_LT((poses[i].t - fk.frames[frame].t).norm(), 1e-12) << "arm " << i << " frame " << frame;
        EXPECT_LT((poses[i].R - fk.frames[frame].R).norm(), 1e-12) << "arm " << i << " frame " << frame;
      }
    }
  }
  EXPECT_GT(hits, 0);
  EXPECT_THROW(c->in_collision_with_pose(same(3, model.home()), -1, poses), std::invalid_argument);
  EXPECT_THROW(c->in_collision_with_pose(same(3, model.home()), static_cast<int>(model.frames().size()), poses),
               std::invalid_argument);
  EXPECT_THROW(c->in_collision_with_pose(same(2, model.home()), 0, poses), std::invalid_argument);
}

TEST(CollisionChecker, UnknownBackendIsRejected) {
  EXPECT_THROW(make_collision_checker(Team({at(0, 0)}), "ode"), std::invalid_argument);
}

TEST(CollisionChecker, FclAndBulletAreBuilt) {
  // This build is expected to carry both cross-checking backends (Debian packages installed).
  const auto names = available_collision_backends();
  EXPECT_NE(std::find(names.begin(), names.end(), "fcl"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "bullet"), names.end());
}
