// The native backend's kernel: exact segment distances on constructed cases.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "armada/collision/collision_checker.hpp"

using namespace armada;

namespace {
double seg(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  return std::sqrt(segment_distance_squared(p1.x(), p1.y(), p1.z(), q1.x(), q1.y(), q1.z(), p2.x(), p2.y(),
                                            p2.z(), q2.x(), q2.y(), q2.z()));
}
// Brute force over a fine grid of both parameters, for reference.
double brute(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  double best = 1e9;
  for (int i = 0; i <= 400; ++i) {
    const Vec3 a = p1 + (q1 - p1) * (i / 400.0);
    // For a fixed point, the closest point on the other segment is exact.
    const Vec3 d = q2 - p2;
    const double t = d.squaredNorm() > 0 ? std::clamp((a - p2).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (a - (p2 + d * t)).norm());
  }
  return best;
}
}  // namespace

TEST(NativeKernel, CrossingSegmentsHaveTheirOffsetAsDistance) {
  EXPECT_NEAR(seg({-1, 0, 0}, {1, 0, 0}, {0, -1, 0.3}, {0, 1, 0.3}), 0.3, 1e-12);
}

TEST(NativeKernel, ParallelSegments) {
  EXPECT_NEAR(seg({0, 0, 0}, {1, 0, 0}, {0.5, 0.2, 0}, {1.5, 0.2, 0}), 0.2, 1e-12);
  EXPECT_NEAR(seg({0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}), 1.0, 1e-12);
}

TEST(NativeKernel, EndpointToInterior) {
  EXPECT_NEAR(seg({0, 0, 0}, {1, 0, 0}, {2, 1, 0}, {2, 3, 0}), std::sqrt(2.0), 1e-12);
}

TEST(NativeKernel, DegenerateSegmentsArePoints) {
  EXPECT_NEAR(seg({0, 0, 0}, {0, 0, 0}, {1, 0, 0}, {1, 0, 0}), 1.0, 1e-12);
  EXPECT_NEAR(seg({0, 0.5, 0}, {0, 0.5, 0}, {-1, 0, 0}, {1, 0, 0}), 0.5, 1e-12);
}

TEST(NativeKernel, MatchesBruteForceOnRandomSegments) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  auto v = [&] { return Vec3(u(rng), u(rng), u(rng)); };
  for (int i = 0; i < 2000; ++i) {
    const Vec3 p1 = v(), q1 = v(), p2 = v(), q2 = v();
    const double exact = seg(p1, q1, p2, q2), ref = brute(p1, q1, p2, q2);
    EXPECT_LE(exact, ref + 1e-12);
    EXPECT_NEAR(exact, ref, 1e-2 * (q1 - p1).norm() + 1e-9);
  }
}
