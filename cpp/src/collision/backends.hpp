// Internal factories of the collision backends.
#pragma once

#include <memory>

#include "armada/collision/collision_checker.hpp"

namespace armada::detail {

/// Throws std::invalid_argument unless Q has one row per arm of a team of `arms` arms.
void check_team_configuration(int arms, const TeamConfiguration& Q);
/// Throws std::invalid_argument unless frame is one of the model's frames.
void check_pose_frame(const ArmModel& model, int frame);

/// The native backend; with confirm, capsule contacts are confirmed on the convex polytopes.
std::unique_ptr<CollisionChecker> make_native_checker(const Team& team, bool confirm);
/// The native backend's clearance checker in one pass: over a team of clearance_model(own, c)
/// (polytopes grown by c / 2, between arms only), its verdicts and distances are those of
/// make_clearance_checker(team of own, c, "native"): each arm against itself and the ground in
/// `own`'s exact geometry, arm pairs in the grown one (which implies contact's between arms).
/// `own` must outlive the checker.
std::unique_ptr<CollisionChecker> make_native_clearance_checker(const Team& grown_team, const ArmModel& own);
#ifdef ARMADA_WITH_FCL
std::unique_ptr<CollisionChecker> make_fcl_checker(const Team& team);
#endif
#ifdef ARMADA_WITH_BULLET
std::unique_ptr<CollisionChecker> make_bullet_checker(const Team& team);
/// The exact backend: Bullet's GJK / EPA on the convex polytopes.
std::unique_ptr<CollisionChecker> make_exact_checker(const Team& team);
#endif

}  // namespace armada::detail
