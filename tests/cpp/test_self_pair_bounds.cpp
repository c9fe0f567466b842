// The joint-space lower bounds of self pairs (collision/self_pair_bounds.hpp): below the exact
// separation everywhere, close to it, periodic, shared by equal models, and what makes exact
// confirmations rare for a single arm.
#include "collision/self_pair_bounds.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "armada/collision/collision_checker.hpp"
#include "collision/convex_distance.hpp"

using namespace armada;
using armada::detail::SelfPairBounds;

namespace {

// The exact separation of the inflated polytopes of frames fa and fb at q (0 when they touch).
double separation(const ArmModel& m, const JointVector& q, int fa, int fb) {
  ArmData data(m);
  forward_kinematics(m, Transform::identity(), q, data);
  const ConvexSpec& A = m.convexes()[m.convex_of_frame(fa)];
  const ConvexSpec& B = m.convexes()[m.convex_of_frame(fb)];
  const double reach = A.margin + B.margin;
  return std::max(0.0, detail::convex_distance(A, data.frames[fa], B, data.frames[fb], std::numeric_limits<double>::infinity(),
                                               -1.0) - reach);
}

}  // namespace

TEST(SelfPairBounds, TablesCoverTheUr5PairsThatTwoJointsMove) {
  const auto bounds = SelfPairBounds::of(ArmModel::ur5());
  const ArmModel& m = ArmModel::ur5();
  // base/upper arm, shoulder/forearm, upper arm/wrist 1, forearm/wrist 2, wrist 1/wrist 3,
  // wrist 1/ee_link: the self pairs with at most two joints between their links.
  ASSERT_EQ(bounds->tables().size(), 6u);
  const int base = m.frame_index("base_link"), upper = m.frame_index("upper_arm_link"), ee = m.frame_index("ee_link");
  ASSERT_NE(bounds->table(base, upper), nullptr);
  EXPECT_EQ(bounds->table(upper, base), bounds->table(base, upper));
  EXPECT_EQ(bounds->table(base, ee), nullptr) << "six joints apart";
  EXPECT_EQ(bounds->table(m.frame_index("wrist_2_link"), ee), nullptr) << "never in contact: no table";
  // Shared by every checker of an equal model; another geometry gets its own.
  EXPECT_EQ(SelfPairBounds::of(ArmModel::ur5()).get(), bounds.get());
  EXPECT_NE(SelfPairBounds::of(m.inflated(0.02)).get(), bounds.get());
  EXPECT_THROW(SelfPairBounds(m, 100), std::invalid_argument);
}

TEST(SelfPairBounds, BoundsStayBelowTheExactSeparationAndNearIt) {
  const ArmModel& m = ArmModel::ur5();
  const auto bounds = SelfPairBounds::of(m);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2 * M_PI, 2 * M_PI);
  for (const auto& t : bounds->tables()) {
    double slack = 0;
    for (int k = 0; k < 2 && t.joint[k] >= 0; ++k) slack += t.rate[k] * t.step[k] / 2;
    int proved = 0, touching = 0;
    for (int trial = 0; trial < 1500; ++trial) {
      JointVector q;
      for (int j = 0; j < kDof; ++j) q[j] = u(rng);
      const double exact = separation(m, q, t.fa, t.fb);
      const double bound = t.lower_bound(q.data());
      ASSERT_LE(bound, exact + 1e-9) << "pair " << t.fa << "-" << t.fb << " trial " << trial;
      // At most twice the slack (grid point to query and back) below the separation, capped.
      ASSERT_GE(bound, std::min(exact, static_cast<double>(t.cap)) - 2 * slack - 1e-6) << "pair " << t.fa << "-" << t.fb;
      proved += bound > 0;
      touching += exact == 0;
      // A turn of any joint gives the same bound.
      JointVector turned = q;
      turned[t.joint[0]] += 2 * M_PI;
      ASSERT_NEAR(t.lower_bound(turned.data()), bound, 1e-9);
    }
    EXPECT_GT(proved, 500) << "pair " << t.fa << "-" << t.fb << " (" << touching << " touching)";
  }
  JointVector q = JointVector::Zero();
  const auto& t = bounds->tables()[0];
  q[t.joint[0]] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(t.lower_bound(q.data()), -std::numeric_limits<double>::infinity());
  q[t.joint[0]] = 1e300;
  EXPECT_EQ(t.lower_bound(q.data()), -std::numeric_limits<double>::infinity());
}

// Before the bounds, every single-arm query confirmed base_link / upper_arm_link exactly (their
// capsules touch at home). Now only configurations near one of the six pairs' contacts do.
TEST(SelfPairBounds, MakeExactConfirmationsRareForOneArm) {
  const ArmModel& m = ArmModel::ur5();
  const Team team(m, {transform_to_pose(Transform::identity())});
  auto native = make_collision_checker(team, "native");
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  int free = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    TeamConfiguration Q(1, kDof);
    for (int j = 0; j < kDof; ++j) Q(0, j) = m.home()[j] + u(rng);
    free += !native->in_collision(Q);
  }
  ASSERT_GT(free, 1000);
  const double fraction = static_cast<double>(native->exact_queries()) / static_cast<double>(native->checks());
  EXPECT_LT(fraction, 0.35) << "share of queries that ran an exact test";
}
