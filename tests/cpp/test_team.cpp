#include "armada/collision/team.hpp"

#include <gtest/gtest.h>

using namespace armada;

namespace {
Pose at(double x, double y) {
  Pose p;
  p << x, y, 0, 0, 0, 0, 1;
  return p;
}
}  // namespace

TEST(Team, BroadPhasePairsOnlyArmsWithinTwiceTheReach) {
  const double reach = ArmModel::ur5().reach();
  const Team team({at(0, 0), at(2 * reach - 0.01, 0), at(2 * reach + 0.01 + 2 * reach, 0)});
  EXPECT_EQ(team.size(), 3);
  EXPECT_TRUE(team.may_interact(0, 1));
  EXPECT_TRUE(team.may_interact(1, 0));
  EXPECT_FALSE(team.may_interact(0, 2));
  EXPECT_FALSE(team.may_interact(0, 0));
}

TEST(Team, RejectsEmptyTeamAndBadQuaternion) {
  EXPECT_THROW(Team(std::vector<Pose>{}), std::invalid_argument);
  Pose bad = at(0, 0);
  bad[6] = 0.5;
  EXPECT_THROW(Team({bad}), std::invalid_argument);
}
