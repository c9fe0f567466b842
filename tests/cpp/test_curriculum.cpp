#include "armada/env/curriculum.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

using namespace armada;

namespace {
CurriculumConfig three_levels(int window) {
  CurriculumConfig c;
  c.enabled = true;
  c.window = window;
  c.graduation_success = 0.7;
  c.levels = {{0.1, 0.2}, {0.05, 0.1}, {0.02, 0.05}};
  return c;
}
}  // namespace

TEST(Curriculum, GraduatesOnlyWhenAFullWindowExceedsTheThreshold) {
  Curriculum c(three_levels(10));
  for (int i = 0; i < 9; ++i) EXPECT_FALSE(c.record(true));  // window not yet full
  EXPECT_EQ(c.level(), 0);
  EXPECT_TRUE(c.record(true));
  EXPECT_EQ(c.level(), 1);
  EXPECT_DOUBLE_EQ(c.tolerances().position_tolerance, 0.05);
  EXPECT_EQ(c.episodes_in_window(), 0);
}

TEST(Curriculum, SeventyPercentExactlyDoesNotGraduate) {
  Curriculum c(three_levels(10));
  for (int i = 0; i < 10; ++i) c.record(i < 7);
  EXPECT_EQ(c.level(), 0);
  EXPECT_DOUBLE_EQ(c.success_rate(), 0.7);
  // The window slides: while the older successes leave and new ones enter it stays at 7 of
  // 10; the first failure to leave makes it 8 of 10.
  for (int i = 0; i < 7; ++i) EXPECT_FALSE(c.record(true)) << i;
  EXPECT_TRUE(c.record(true));
  EXPECT_EQ(c.level(), 1);
}

TEST(Curriculum, StaysAtTheLastLevel) {
  Curriculum c(three_levels(1));
  EXPECT_TRUE(c.record(true));
  EXPECT_TRUE(c.record(true));
  EXPECT_FALSE(c.record(true));
  EXPECT_EQ(c.level(), 2);
}

TEST(Curriculum, SetLevelChecksItsRange) {
  Curriculum c(three_levels(5));
  c.set_level(2);
  EXPECT_EQ(c.level(), 2);
  EXPECT_THROW(c.set_level(3), std::invalid_argument);
  EXPECT_THROW(c.set_level(-1), std::invalid_argument);
  EXPECT_THROW(Curriculum(CurriculumConfig{}), std::invalid_argument);
}
