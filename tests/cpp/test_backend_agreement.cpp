// The capsule-model backends (native capsules, FCL, Bullet) agree on random near-contact composite
// configurations, and the default native backend (capsules confirmed on the convex polytopes)
// gives the exact backend's verdicts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <random>

#include "armada/collision/collision_checker.hpp"
#include "armada/task/task_sampler.hpp"

using namespace armada;

namespace {

// Bases by the task sampler's random walk (steps U(-1, 1)^2 m, pairs > 0.3 m apart, random yaw).
std::vector<Pose> random_layout(int n, std::mt19937_64& rng) {
  std::vector<Pose> poses;
  while (!random_walk_layout(n, TaskSamplerOptions{}, rng, poses)) {
  }
  return poses;
}

// Configurations per agreement test: a seeded 10,000 in the test suite; the 100,000-configuration
// runs are bench/bench_agreement.py's (ARMADA_AGREEMENT_SAMPLES sets the count).
constexpr long kTestSamples = 10000;

long samples_from_env(long fallback) {
  const char* s = std::getenv("ARMADA_AGREEMENT_SAMPLES");
  return s ? std::atol(s) : fallback;
}

}  // namespace

TEST(BackendAgreement, VerdictsAgreeOnNearContactConfigurations) {
  const auto names = available_collision_backends();
  ASSERT_EQ(names.size(), 5u) << "needs the fcl and bullet backends";
  const long wanted = samples_from_env(kTestSamples);
  const double band = 0.02;       // near contact: |min distance| < 2 cm
  const double tolerance = 1e-6;  // verdicts may differ only this close to contact (GJK/MPR tolerance)
  std::mt19937_64 rng(2024);
  long tested = 0, colliding = 0, disagreements_in_tolerance = 0;
  double max_distance_error = 0;
  while (tested < wanted) {
    const int n = 2 + static_cast<int>(rng() % 3);
    const Team team(random_layout(n, rng));
    auto native = make_collision_checker(team, "capsules");
    auto fcl = make_collision_checker(team, "fcl");
    auto bullet = make_collision_checker(team, "bullet");
    const ArmModel& m = team.model();
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 2000 && tested < wanted; ++k) {
      TeamConfiguration Q(n, kDof);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < kDof; ++j) Q(i, j) = m.lower()[j] + u(rng) * (m.upper()[j] - m.lower()[j]);
      }
      const double d = native->min_distance(Q);
      if (std::abs(d) > band) continue;
      ++tested;
      const bool a = native->in_collision(Q);
      ASSERT_EQ(a, d < 0) << "native verdict and distance disagree";
      colliding += a;
      const bool b = fcl->in_collision(Q), c = bullet->in_collision(Q);
      if (a != b || a != c) {
        ASSERT_LT(std::abs(d), tolerance) << "native " << a << " fcl " << b << " bullet " << c << " at distance " << d;
        ++disagreements_in_tolerance;
      }
      if (tested % 200 == 0) {
        // Distances: FCL's capsule-capsule distance and Bullet's GJK (double build) are exact for separated
        // shapes, while its EPA penetration depth is only an estimate, so only its sign is checked.
        const double df = fcl->min_distance(Q), db = bullet->min_distance(Q);
        EXPECT_NEAR(df, d, 1e-6);
        max_distance_error = std::max(max_distance_error, std::abs(df - d));
        if (d > 0) {
          EXPECT_NEAR(db, d, 1e-6);
          max_distance_error = std::max(max_distance_error, std::abs(db - d));
        } else {
          EXPECT_LE(db, 1e-6);
        }
        std::vector<char> fa, fb, fc;
        native->colliding_arms(Q, fa);
        fcl->colliding_arms(Q, fb);
        bullet->colliding_arms(Q, fc);
        if (std::abs(d) > tolerance) {
          EXPECT_EQ(fa, fb);
          EXPECT_EQ(fa, fc);
        }
      }
    }
  }
  std::printf("[agreement] %ld near-contact configurations (%ld colliding), %ld verdicts differing within "
              "%.0e m of contact, max min_distance difference %.2e m\n",
              tested, colliding, disagreements_in_tolerance, tolerance, max_distance_error);
  // The capsule model is conservative: near its contact most configurations touch.
  EXPECT_GT(colliding, tested / 10);
  EXPECT_GT(tested - colliding, tested / 50);
}

TEST(BackendAgreement, LargeTeamsAgreeAcrossArmBlocks) {
  // The native backend works on blocks of eight arms: teams of 8-17 arms fill one block, spill
  // into a second (mostly padding) and a third. Configurations near home in tight layouts
  // give arm-arm contacts as well as free configurations. The capsule model alone against FCL,
  // and the default native backend against the exact one.
  const auto names = available_collision_backends();
  ASSERT_NE(std::find(names.begin(), names.end(), "fcl"), names.end()) << "needs the fcl backend";
  ASSERT_NE(std::find(names.begin(), names.end(), "exact"), names.end()) << "needs the exact backend";
  for (const char* pair : {"capsules/fcl", "native/exact"}) {
  const std::string first(pair, std::strchr(pair, '/')), second(std::strchr(pair, '/') + 1);
  std::mt19937_64 rng(77);
  TaskSamplerOptions tight;
  tight.base_step = 0.6;
  long colliding = 0, free = 0;
  for (int n : {8, 9, 12, 17}) {
    std::vector<Pose> poses;
    while (!random_walk_layout(n, tight, rng, poses)) {
    }
    const Team team(poses);
    auto native = make_collision_checker(team, "capsules");
    auto fcl = make_collision_checker(team, "fcl");
    std::uniform_real_distribution<double> u(-0.8, 0.8);
    for (int k = 0; k < 120; ++k) {
      // Arms near home; in every other configuration the colliding arms are resampled
      // until the team is free (or 200 tries), so that free configurations near contact occur.
      TeamConfiguration Q(n, kDof);
      auto resample = [&](int i) {
        for (int j = 0; j < kDof; ++j) Q(i, j) = team.model().home()[j] + u(rng);
      };
      for (int i = 0; i < n; ++i) resample(i);
      std::vector<char> hit;
      for (int repair = 0; k % 2 == 0 && repair < 200 && native->colliding_arms(Q, hit); ++repair) {
        for (int i = 0; i < n; ++i) {
          if (hit[i]) resample(i);
        }
      }
      const double d = native->min_distance(Q);
      const bool a = native->in_collision(Q);
      ASSERT_EQ(a, first == "native" ? d <= 0 : d < 0) << first << " verdict and distance disagree";
      // Separated shapes' distances agree; penetration depths differ between EPA and the
      // native face-normal bound, so only their sign is compared.
      const double df = fcl->min_distance(Q);
      if (d > 0 || first == "capsules") {
        EXPECT_NEAR(df, d, first == "capsules" ? 1e-6 : 2e-5) << pair;
      } else {
        EXPECT_LE(df, 1e-6) << pair;
      }
      std::vector<char> fa, fb;
      native->colliding_arms(Q, fa);
      fcl->colliding_arms(Q, fb);
      if (std::abs(d) > 1e-6) {
        EXPECT_EQ(a, fcl->in_collision(Q));
        EXPECT_EQ(fa, fb) << n << " arms";
      }
      (a ? colliding : free) += 1;
    }
  }
  std::printf("[large teams, %s] %ld colliding and %ld free configurations of 8-17 arms\n", pair, colliding, free);
  EXPECT_GT(colliding, 60);
  EXPECT_GT(free, 60);
  }
}

namespace {

// Native (capsules confirmed on the polytopes) against exact (Bullet GJK / EPA on them) on
// `wanted` configurations of 1-8 arms: uniform ones when near is false, else those within 2 cm
// of contact under the exact geometry. Returns the colliding count.
long native_matches_exact(long wanted, bool near, unsigned seed) {
  const double band = 0.02, tolerance = 1e-6;
  std::mt19937_64 rng(seed);
  long tested = 0, colliding = 0, confirmed = 0, queries = 0, within_tolerance = 0;
  while (tested < wanted) {
    const int n = 1 + static_cast<int>(rng() % 8);
    const Team team(random_layout(n, rng));
    auto native = make_collision_checker(team, "native");
    auto exact = make_collision_checker(team, "exact");
    const ArmModel& m = team.model();
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 500 && tested < wanted; ++k) {
      TeamConfiguration Q(n, kDof);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < kDof; ++j) Q(i, j) = m.lower()[j] + u(rng) * (m.upper()[j] - m.lower()[j]);
      }
      double d = 0;
      if (near) {
        d = exact->min_distance(Q);
        if (std::abs(d) > band) continue;
      }
      ++tested;
      const long long before = native->exact_queries();
      const bool a = native->in_collision(Q), b = exact->in_collision(Q);
      ++queries;
      confirmed += native->exact_queries() > before;
      if (a != b) {
        const double dist = near ? d : exact->min_distance(Q);
        EXPECT_LT(std::abs(dist), tolerance) << n << " arms: native " << a << " exact " << b << " at distance " << dist;
        ++within_tolerance;
      }
      colliding += b;
      if (tested % 100 == 0) {
        // Per-arm verdicts and distances: the native GJK distance is exact for separated
        // polytopes; an interpenetration depth differs between EPA and the face-normal bound.
        std::vector<char> fa, fb;
        native->colliding_arms(Q, fa);
        exact->colliding_arms(Q, fb);
        const double dn = native->min_distance(Q), de = exact->min_distance(Q);
        EXPECT_EQ(dn <= 0, a) << "native distance " << dn << " and verdict disagree";
        if (std::abs(de) > tolerance) {
          EXPECT_EQ(fa, fb) << n << " arms";
          EXPECT_EQ(dn <= 0, de <= 0) << "native " << dn << " exact " << de;
        }
        // Bullet's GJK stops at a relative tolerance that leaves up to ~1e-5 m at these
        // distances; the native one matches a brute-force distance to 1e-7 (test_convex_distance).
        if (de > 0) {
          EXPECT_NEAR(dn, de, 2e-5);
        }
      }
    }
  }
  std::printf("[native vs exact, %s] %ld configurations of 1-8 arms (%ld colliding), %ld needed an exact "
              "confirmation (%.1f%%), %ld verdicts differing within %.0e m of contact\n",
              near ? "near contact" : "uniform", tested, colliding, confirmed, 100.0 * confirmed / queries,
              within_tolerance, tolerance);
  return colliding;
}

}  // namespace

TEST(BackendAgreement, NativeGivesExactVerdictsOnUniformConfigurations) {
  const auto names = available_collision_backends();
  ASSERT_NE(std::find(names.begin(), names.end(), "exact"), names.end()) << "needs the exact (Bullet) backend";
  const long wanted = samples_from_env(kTestSamples);
  const long colliding = native_matches_exact(wanted, false, 11);
  EXPECT_GT(colliding, wanted / 10);
  // Uniform configurations of several arms almost all collide; some are free.
  EXPECT_GT(wanted - colliding, wanted / 400);
}

TEST(BackendAgreement, NativeGivesExactVerdictsNearContact) {
  const auto names = available_collision_backends();
  ASSERT_NE(std::find(names.begin(), names.end(), "exact"), names.end()) << "needs the exact (Bullet) backend";
  const long wanted = samples_from_env(kTestSamples);
  const long colliding = native_matches_exact(wanted, true, 12);
  EXPECT_GT(colliding, wanted / 10);
  EXPECT_GT(wanted - colliding, wanted / 10);
}
