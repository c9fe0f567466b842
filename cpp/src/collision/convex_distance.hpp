// Distances between the model's convex polytopes: GJK (Gilbert, Johnson, Keerthi, "A fast
// procedure for computing the distance between complex objects in three-dimensional space",
// IEEE J. Robotics and Automation 1988) with the closest-point sub-steps of Ericson, Real-Time
// Collision Detection (5.1.5, 9.5), and a separating-axis depth for interpenetrating pairs.
#pragma once

#include "armada/robot/arm_model.hpp"

namespace armada::detail {

/// The distance between the polytopes A (posed by TA) and B (posed by TB), margins excluded:
/// 0 when they intersect. The search stops as soon as the distance is known to exceed
/// `stop_above` (returning a lower bound greater than it) or to be at most `stop_at_or_below`
/// (returning an upper bound no greater than it); otherwise it converges to 1e-9 m. With
/// `direction`, the last search direction is written there (world frame, from B towards A):
/// when the distance exceeds stop_above, the polytopes are apart by more than that along it.
/// With `warm` (a world direction from B towards A, such as a previous `direction`), the search
/// starts from the point of A - B farthest against it, which is close to the answer when the
/// direction is close to the separating one.
double convex_distance(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB,
                       double stop_above, double stop_at_or_below, Vec3* direction = nullptr,
                       const Vec3* warm = nullptr);

/// The gap between A and B along the unit world direction d (from B towards A): the smallest
/// d.(a - b), margins excluded. Positive values prove the polytopes that far apart.
double convex_gap_along(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB,
                        const Vec3& d);

/// True when the inflated polytopes touch: the polytopes are at most A.margin + B.margin apart.
inline bool convex_touch(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB) {
  const double reach = A.margin + B.margin;
  return convex_distance(A, TA, B, TB, reach, reach) <= reach;
}

/// Signed distance of the inflated polytopes: their separation when apart, and minus a
/// penetration depth when they overlap. Apart by more than the margins, it is exact (GJK);
/// when the polytopes themselves intersect, the depth is the smallest overlap along the two
/// polytopes' face normals (an upper bound of the true depth, equal to it for face contacts).
double convex_signed_distance(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB);

/// True when the frame-aligned boxes that contain the inflated polytopes (ConvexSpec::box_half)
/// are disjoint: a separating-axis test over the boxes' 15 axes (Gottschalk, Lin, Manocha,
/// "OBBTree", SIGGRAPH 1996). Disjoint boxes prove the polytopes apart.
bool convex_boxes_apart(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB);

/// The lowest world z of the frame-aligned box that contains the inflated polytope (posed by T):
/// a lower bound of its lowest point.
double convex_box_bottom(const ConvexSpec& A, const Transform& T);

/// Signed distance of the inflated polytope (posed by T) above the plane z = height.
double convex_height_above(const ConvexSpec& A, const Transform& T, double height);

}  // namespace armada::detail
