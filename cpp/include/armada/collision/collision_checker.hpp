// Multi-arm collision checking over a team: self collision, arm-arm and ground, with backends.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "armada/collision/team.hpp"

namespace armada {

/// World-frame capsules of every arm of a team, in a structure-of-arrays layout, plus the lists
/// of capsule pairs that may collide. Shared by all backends so they test identical primitives.
struct TeamCapsules {
  /// Capsules per arm (the model's capsule count).
  int per_arm = 0;
  /// Segment ends and radius of capsule k = arm * per_arm + c.
  std::vector<double> ax, ay, az, bx, by, bz, r;
  /// Local capsule index pairs (c1, c2) of one arm checked for self collision: those of links
  /// that are neither excluded nor proved never in contact, and for the capsule model alone
  /// not capsule-excluded either (ArmModel::capsule_excluded_pairs).
  std::vector<std::pair<int, int>> self_pairs;
  /// Local capsule indices checked against the ground plane.
  std::vector<int> ground_capsules;
  /// Arm pairs (i < j) whose bases are close enough to interact.
  std::vector<std::pair<int, int>> arm_pairs;
  /// Ground plane height (world z).
  double ground_height = -0.01;

  /// Sizes the buffers and builds the pair lists of a team: for the capsule model alone, or
  /// with exact_pairs for a broad phase of the exact geometry (every pair it checks).
  explicit TeamCapsules(const Team& team, bool exact_pairs = false);
  /// Computes the world capsules of every arm for configuration Q (n x 6), without allocating.
  void update(const Team& team, const TeamConfiguration& Q, ArmData& scratch);
  /// Computes the world capsules of one arm for its joint vector q.
  void update_arm(const Team& team, int arm, const JointVector& q, ArmData& scratch);
};

/// Checks composite configurations of a team for collisions. The collision model is the arm
/// model's convex polytopes (backends "native", the default, and "exact") or its capsules
/// ("capsules", "fcl", "bullet": conservative, for speed and cross-checks). Not thread-safe (each instance
/// owns scratch buffers); make one per thread. Create with make_collision_checker. Every query
/// throws std::invalid_argument for a configuration whose row count is not the team's arm count.
class CollisionChecker {
 public:
  virtual ~CollisionChecker() = default;

  /// True when any arm touches another arm, itself (non-excluded link pairs) or the ground.
  virtual bool in_collision(const TeamConfiguration& Q) = 0;
  /// Whether each of `count` configurations collides, in one call: configuration b is the
  /// row-major n x 6 block at Q + b * n * 6 (a (count, n, 6) array) and its verdict goes to
  /// out[b], the same as in_collision's. The native backend fills its SIMD lanes across
  /// configurations: a team of n <= 4 arms has 8 / n configurations checked per query. checks()
  /// grows by count.
  virtual void in_collision_batch(const double* Q, std::size_t count, bool* out);
  /// For a team whose last arm moves while the others hold Q's rows: out[b] is whether the last
  /// arm at configuration b (the 6 joints at samples + 6 b) touches itself, the ground or another
  /// arm, which is colliding_arms' verdict for that arm with Q's last row replaced. The other
  /// arms' contacts among themselves do not count. The native backend checks eight samples per
  /// query, the other arms' kinematics once for them all. checks() grows by count.
  /// With range_end > 0, the samples form two ranges, [0, range_end) and [range_end, count), and
  /// a caller needs each range's first colliding sample only: every verdict up to and including
  /// it is exact, and later samples of that range may be reported free without a test.
  virtual void moving_arm_collisions(const TeamConfiguration& Q, const double* samples, std::size_t count, bool* out,
                                     std::size_t range_end = 0);
  /// moving_arm_collisions against two placements of the other arms at once: out_a[b] is the
  /// verdict with the others at Qa's rows, out_b[b] with them at Qb's (the last rows of Qa and Qb
  /// are not read), the same verdicts as two calls (range_end as there, for each placement). The
  /// native backend computes the moving arm's kinematics and its self and ground tests once for
  /// both. checks() grows by 2 count.
  virtual void moving_arm_collisions_twice(const TeamConfiguration& Qa, const TeamConfiguration& Qb,
                                           const double* samples, std::size_t count, bool* out_a, bool* out_b,
                                           std::size_t range_end = 0);
  /// in_collision(Q), also writing the world transform of frame `frame` of every arm i to
  /// poses[i] (resized to the arm count), computed once: the native backend takes it from the
  /// kinematics of its own query, so a caller that needs, say, the end effectors' poses at every
  /// substep does not compute the arms' kinematics twice; other backends run forward kinematics.
  /// Throws std::invalid_argument for a frame outside the model's frames.
  virtual bool in_collision_with_pose(const TeamConfiguration& Q, int frame, std::vector<Transform>& poses);
  /// in_collision_with_pose for each of `count` configurations (laid out as in_collision_batch's):
  /// out[b] is configuration b's verdict and poses[b * n + i] (poses resized to count * n) the
  /// world transform of frame `frame` of arm i at it, both equal to in_collision_with_pose's bit
  /// for bit. The native backend fills its SIMD lanes across configurations (batch_width() of
  /// them per query), so that an env checks the substeps of a step together. checks() grows by
  /// count. Throws as in_collision_with_pose.
  virtual void in_collision_batch_with_pose(const double* Q, std::size_t count, int frame, bool* out,
                                            std::vector<Transform>& poses);
  /// How many configurations one query of in_collision_batch and in_collision_batch_with_pose
  /// checks for the price of one: 8 / n for the native backend's teams of n <= 4 arms, else 1.
  virtual int batch_width() const { return 1; }
  /// Sets colliding[i] to whether arm i is in any collision; returns whether any arm is.
  virtual bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) = 0;
  /// The smallest signed separation (m) between two bodies that may collide, the ground
  /// included; <= 0 exactly when in_collision. Returns +inf when no pair may collide.
  virtual double min_distance(const TeamConfiguration& Q) = 0;
  /// The smallest signed separation (m) between bodies of two different arms: min_distance
  /// without the self pairs and the ground; <= 0 exactly when two arms touch. Returns +inf for
  /// a team of one arm.
  virtual double arm_distance(const TeamConfiguration& Q) = 0;
  /// arm_distance(Q) where that is <= `cap`, else some value > cap (possibly +inf): the query of
  /// a caller that only wants near pairs. The native backend skips the arm pairs whose boxes are
  /// farther apart than cap and the link pairs whose capsule bound is above it, so a far pair
  /// costs no exact test. The default returns arm_distance(Q).
  virtual double arm_distance_within(const TeamConfiguration& Q, double cap) { (void)cap; return arm_distance(Q); }
  /// True when the straight joint-space edge Qa -> Qb collides anywhere when sampled so that
  /// consecutive samples differ by at most `resolution` rad in every joint (both ends included).
  /// With check_start false, Qa is taken as known to be collision-free (a planner's tree node).
  /// Samples are checked ends first, then in bisection order (see motion_samples); the native
  /// backend checks several samples of a small team at once.
  virtual bool motion_in_collision(const TeamConfiguration& Qa, const TeamConfiguration& Qb,
                                   double resolution = 0.05, bool check_start = true);
  /// Number of in_collision calls since creation (motion checks count every sample).
  long long checks() const { return checks_; }
  /// Number of queries since creation that ran an exact (convex polytope) test: every query of
  /// the exact backend, the queries whose capsule contacts the native backend had to confirm,
  /// none for the capsule-model backends.
  long long exact_queries() const { return exact_queries_; }
  /// Of those, the queries that ran a GJK search: the native backend settles the others with the
  /// links' boxes or the axis that last separated the pair (equal to exact_queries for the exact
  /// backend, 0 for the capsule-model backends).
  long long gjk_queries() const { return gjk_queries_; }
  /// The team this checker was made for.
  const Team& team() const { return team_; }
  /// Backend name: "native", "capsules", "exact", "fcl" or "bullet".
  virtual const char* backend() const = 0;

 protected:
  explicit CollisionChecker(const Team& team) : team_(team) {}
  /// The samples of the edge Qa -> Qb that motion_in_collision checks, in its order: sample i
  /// of `steps` is Qa + (Qb - Qa) * i / steps, with i = steps (exactly Qb) first, then i = 0
  /// (exactly Qa) when check_start, then the interior in bisection order. Validates the
  /// arguments and returns steps.
  int motion_samples(const TeamConfiguration& Qa, const TeamConfiguration& Qb, double resolution, bool check_start,
                     std::vector<int>& order) const;
  /// Sample i of `steps` of the edge Qa -> Qb (see motion_samples), written to `out`.
  static void motion_sample(const TeamConfiguration& Qa, const TeamConfiguration& Qb, int i, int steps,
                            TeamConfiguration& out);
  Team team_;
  long long checks_ = 0;
  long long exact_queries_ = 0;
  long long gjk_queries_ = 0;

 private:
  TeamConfiguration motion_scratch_;
  std::vector<int> motion_order_;
  std::unique_ptr<ArmData> pose_scratch_;
};

/// Names of the backends compiled into this build ("native" and "capsules" always; "exact" and
/// "bullet" with Bullet, "fcl" with FCL).
std::vector<std::string> available_collision_backends();

/// Makes a checker. Backends: "native" (the default: SIMD capsules as the broad phase, every
/// capsule contact confirmed by GJK on the convex polytopes, so its verdicts are the exact
/// geometry's), "capsules" (the same capsules alone, conservative), "exact" (Bullet GJK / EPA
/// on the polytopes, the reference), "fcl" and "bullet" (the capsule model in FCL and Bullet, for
/// cross-checks). Throws std::invalid_argument for an unknown backend or one not compiled in.
std::unique_ptr<CollisionChecker> make_collision_checker(const Team& team,
                                                         const std::string& backend = "native");

/// A checker whose verdict is `backend`'s exact one or'ed with "two arms come within `clearance`
/// metres of each other" (a native checker on the model grown by half the clearance, between
/// arms only; self pairs and the ground keep the exact geometry). Planners use it for paths
/// that keep a margin between arms (BiRRTOptions::clearance); its min_distance is the smaller
/// of the exact separation and the arms' separation less the clearance. Its backend() is
/// "clearance" and its counters are the exact checker's. With clearance 0 it is `backend`'s
/// checker. Throws std::invalid_argument for a negative or non-finite clearance.
std::unique_ptr<CollisionChecker> make_clearance_checker(const Team& team, double clearance,
                                                         const std::string& backend = "native");
/// The model a clearance checker checks between arms: `model` grown by half the clearance,
/// between arms only (ArmModel::inflated). Growing a model recomputes every polytope's derived
/// data, so a caller that checks many teams of one model and clearance (the safety filter, a
/// team per neighbourhood it meets) grows it once. Throws as make_clearance_checker.
std::shared_ptr<const ArmModel> clearance_model(const ArmModel& model, double clearance);

/// Squared distance between segments p1-q1 and p2-q2, given the reciprocal squared lengths
/// inv_a = 1/|q1-p1|^2 and inv_e = 1/|q2-p2|^2 (0, or any finite value, for a point): a
/// capsule's length is fixed, so callers precompute them and only one division is left.
/// Closest points on the infinite lines, then t clamped and s re-solved for the clamped t
/// (Ericson, Real-Time Collision Detection, 5.1.9), written without branches; exact for
/// non-degenerate and degenerate segments alike.
template <typename Real>
inline Real segment_distance_squared_inv(Real p1x, Real p1y, Real p1z, Real q1x, Real q1y, Real q1z,
                                         Real inv_a, Real p2x, Real p2y, Real p2z, Real q2x, Real q2y,
                                         Real q2z, Real inv_e) {
  const Real d1x = q1x - p1x, d1y = q1y - p1y, d1z = q1z - p1z;
  const Real d2x = q2x - p2x, d2y = q2y - p2y, d2z = q2z - p2z;
  const Real rx = p1x - p2x, ry = p1y - p2y, rz = p1z - p2z;
  const Real a = d1x * d1x + d1y * d1y + d1z * d1z;
  const Real e = d2x * d2x + d2y * d2y + d2z * d2z;
  const Real f = d2x * rx + d2y * ry + d2z * rz;
  const Real c = d1x * rx + d1y * ry + d1z * rz;
  const Real b = d1x * d2x + d1y * d2y + d1z * d2z;
  const Real denom = a * e - b * b;
  auto clamp01 = [](Real x) { return x < Real(0) ? Real(0) : (x > Real(1) ? Real(1) : x); };
  Real s = denom > Real(1e-12) * a * e ? clamp01((b * f - c * e) / denom) : Real(0);
  const Real t = clamp01((b * s + f) * inv_e);
  s = clamp01((b * t - c) * inv_a);
  const Real dx = rx + d1x * s - d2x * t;
  const Real dy = ry + d1y * s - d2y * t;
  const Real dz = rz + d1z * s - d2z * t;
  return dx * dx + dy * dy + dz * dz;
}

/// Squared distance between segments p1-q1 and p2-q2 (see segment_distance_squared_inv).
template <typename Real>
inline Real segment_distance_squared(Real p1x, Real p1y, Real p1z, Real q1x, Real q1y, Real q1z,
                                     Real p2x, Real p2y, Real p2z, Real q2x, Real q2y, Real q2z) {
  const Real tiny = Real(1e-12);
  const Real d1x = q1x - p1x, d1y = q1y - p1y, d1z = q1z - p1z;
  const Real d2x = q2x - p2x, d2y = q2y - p2y, d2z = q2z - p2z;
  const Real a = d1x * d1x + d1y * d1y + d1z * d1z;
  const Real e = d2x * d2x + d2y * d2y + d2z * d2z;
  return segment_distance_squared_inv(p1x, p1y, p1z, q1x, q1y, q1z, Real(1) / (a > tiny ? a : tiny), p2x, p2y,
                                      p2z, q2x, q2y, q2z, Real(1) / (e > tiny ? e : tiny));
}

}  // namespace armada
