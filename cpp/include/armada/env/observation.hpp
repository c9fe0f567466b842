// Layout of the per-arm observation (paper section 4.3 and supplementary section 8).
#pragma once

#include <cmath>

namespace armada {

/// Each arm observes a sequence over the arms whose bases lie within the observation radius of
/// its own (itself included), sorted by decreasing base distance so that the observing arm is
/// the last element. Every element describes one arm j in the observing arm's base frame, as
/// 107 floats at these offsets (positions in m, quaternions xyzw with w >= 0):
///
/// | offset | size | content                                             |
/// |--------|------|-----------------------------------------------------|
/// | 0      | 6    | joint positions of arm j at t-1 (rad)               |
/// | 6      | 6    | joint positions of arm j at t                       |
/// | 12     | 7    | end-effector pose at t-1                            |
/// | 19     | 7    | end-effector pose at t                              |
/// | 26     | 7    | target end-effector pose at t-1                     |
/// | 33     | 7    | target end-effector pose at t                       |
/// | 40     | 30   | the 10 link positions (reference points) at t-1     |
/// | 70     | 30   | the 10 link positions at t                          |
/// | 100    | 7    | base pose of arm j                                  |
///
/// After a reset, t-1 repeats t. Time t is after the latest action; target(t) is the target
/// that action was judged against.
namespace obs {
/// Floats per sequence element.
inline constexpr int kElementSize = 107;
/// Offset of q(t-1).
inline constexpr int kJointsPrev = 0;
/// Offset of q(t).
inline constexpr int kJoints = 6;
/// Offset of the end-effector pose at t-1.
inline constexpr int kEndEffectorPrev = 12;
/// Offset of the end-effector pose at t.
inline constexpr int kEndEffector = 19;
/// Offset of the target pose at t-1.
inline constexpr int kTargetPrev = 26;
/// Offset of the target pose at t.
inline constexpr int kTarget = 33;
/// Offset of the link positions at t-1.
inline constexpr int kLinksPrev = 40;
/// Offset of the link positions at t.
inline constexpr int kLinks = 70;
/// Offset of the base pose.
inline constexpr int kBase = 100;
/// Number of link positions (reference points).
inline constexpr int kLinkCount = 10;
static_assert(kBase + 7 == kElementSize, "the element layout must add up to 107 floats");

/// Distance (m) of element `el`'s end effector from its target, at t (at t-1 with prev).
inline double target_error(const float* el, bool prev = false) {
  const int ee = prev ? kEndEffectorPrev : kEndEffector;
  const int target = prev ? kTargetPrev : kTarget;
  double d2 = 0;
  for (int k = 0; k < 3; ++k) {
    const double d = static_cast<double>(el[ee + k]) - el[target + k];
    d2 += d * d;
  }
  return std::sqrt(d2);
}
}  // namespace obs

}  // namespace armada
