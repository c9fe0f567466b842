#include "robot/fast_sincos.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

using armada::detail::sincos_batch;

TEST(FastSincos, MatchesLibmToTheLastBits) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-20.0, 20.0);
  double max_err = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    double x[4] = {u(rng), u(rng) * 1e-3, std::round(u(rng)) * M_PI / 2, u(rng)}, s[4], c[4];
    sincos_batch<4>(x, s, c);
    for (int i = 0; i < 4; ++i) {
      max_err = std::max({max_err, std::abs(s[i] - std::sin(x[i])), std::abs(c[i] - std::cos(x[i]))});
    }
  }
  EXPECT_LT(max_err, 1e-15);
}

TEST(FastSincos, LargeAndNonFiniteAnglesFallBackToLibm) {
  double x[3] = {1e7, NAN, INFINITY}, s[3], c[3];
  sincos_batch<3>(x, s, c);
  EXPECT_DOUBLE_EQ(s[0], std::sin(1e7));
  EXPECT_TRUE(std::isnan(s[1]) && std::isnan(c[2]));
}

TEST(FastSincos, ArraysOfAnyLengthMatchLibmWithFallbacksInside) {
  // Lengths that leave vector remainders, with out-of-range angles between in-range ones.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-7.0, 7.0);
  for (int n : {1, 5, 8, 13, 48, 67}) {
    std::vector<double> x(n), s(n), c(n);
    for (int i = 0; i < n; ++i) x[i] = i % 7 == 3 ? 3e5 + i : u(rng);
    armada::detail::sincos_array(x.data(), s.data(), c.data(), n);
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(s[i], std::sin(x[i]), 1e-15) << "n " << n << " i " << i;
      EXPECT_NEAR(c[i], std::cos(x[i]), 1e-15) << "n " << n << " i " << i;
    }
  }
}
