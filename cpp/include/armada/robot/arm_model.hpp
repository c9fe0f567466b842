// The arm model (kinematic chain, limits, home, collision capsules) and its per-thread data.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "armada/robot/transform.hpp"

namespace armada {

/// Number of joints of every arm armada plans for (the policy outputs 6 joint steps).
inline constexpr int kDof = 6;
/// A joint vector of one arm.
using JointVector = Eigen::Matrix<double, kDof, 1>;
/// Geometric Jacobian of the end effector: rows 0-2 linear velocity, rows 3-5 angular velocity.
using Jacobian = Eigen::Matrix<double, 6, kDof>;

/// One frame of the kinematic tree: either moved by a revolute joint or fixed to its parent.
struct FrameSpec {
  /// Frame (link) name, as in the URDF.
  std::string name;
  /// Index of the parent frame, -1 for the root (the arm's base pose).
  int parent = -1;
  /// Index of the joint that moves this frame, or -1 for a fixed frame.
  int joint = -1;
  /// Transform from the parent frame to this frame at joint angle zero.
  Transform origin;
  /// Unit joint axis in this frame (ignored for fixed frames).
  Vec3 axis = Vec3::UnitZ();
  /// Whether origin.R is exactly the identity (FK skips the product).
  bool origin_rotation_identity = false;
  /// 0, 1 or 2 when the axis is +x, +y or +z exactly (FK rotates two columns), else -1.
  int unit_axis = -1;
};

/// One revolute joint: its name, limits and the frame it moves.
struct JointSpec {
  /// Joint name, as in the URDF.
  std::string name;
  /// Index of the frame this joint moves.
  int frame = -1;
  /// Lower position limit in radians.
  double lower = 0;
  /// Upper position limit in radians.
  double upper = 0;
  /// Velocity limit in rad/s.
  double velocity = 0;
};

/// A capsule attached to a frame: all points within `radius` of the segment a-b (frame coordinates).
/// A sphere is a capsule with a == b.
struct CapsuleSpec {
  /// Index of the frame the capsule is attached to.
  int frame = -1;
  /// First end of the axis segment.
  Vec3 a = Vec3::Zero();
  /// Second end of the axis segment.
  Vec3 b = Vec3::Zero();
  /// Radius in metres.
  double radius = 0;
};

/// The exact collision geometry of one frame: a convex polytope (frame coordinates) inflated by
/// `margin`, i.e. every point within `margin` of the polytope. For the UR5 these are the convex
/// hulls of the URDF's meshes with PyBullet's 1 mm collision margin, and the ee_link box.
struct ConvexSpec {
  /// Index of the frame the polytope is attached to.
  int frame = -1;
  /// The polytope's vertices (its convex hull is the polytope).
  std::vector<Vec3> vertices;
  /// Its boundary as triangles of vertex indices, counter-clockwise seen from outside.
  std::vector<std::array<int, 3>> triangles;
  /// Unit outward normal of each triangle (computed by the model).
  std::vector<Vec3> normals;
  /// Inflation radius in metres (0 for a sharp polytope).
  double margin = 0;
  /// Centre of the frame-aligned box that contains the inflated polytope, and of a sphere that
  /// contains it (computed by the model).
  Vec3 box_centre = Vec3::Zero();
  /// Radius of that sphere, the margin included.
  double bound_radius = 0;
  /// Half extents of that box, the margin included.
  Vec3 box_half = Vec3::Zero();
  /// The vertices as three rows (x, y, z) of `soa_stride` doubles each, padded with copies of
  /// vertex 0 to a multiple of 8 (computed by the model): support scans run eight at a time.
  std::vector<double> soa;
  /// Doubles per row of soa.
  int soa_stride = 0;
  /// The vertices' neighbours along the triangles' edges, in compressed rows: those of vertex i
  /// are neighbours[neighbour_start[i] .. neighbour_start[i + 1]) (computed by the model).
  std::vector<int> neighbour_start, neighbours;
  /// Whether support queries may climb the edge graph instead of scanning every vertex: true
  /// when the polytope has more than 16 vertices, every vertex lies on a triangle and every
  /// vertex lies behind every triangle's plane (within 1e-12 m), so that a vertex no neighbour
  /// beats along a direction is the farthest of all (computed by the model).
  bool climb = false;
  /// For climbing: the farthest vertex along -x, +x, -y, +y, -z, +z (frame axes), a start
  /// near the answer for any direction (computed by the model).
  int axis_vertex[6] = {0, 0, 0, 0, 0, 0};
  /// Computes normals, the box, bound_radius and soa from vertices, triangles and
  /// margin (the model does this for every polytope it loads).
  void compute_derived();
};

/// A point rigidly attached to a frame (the observation's link positions).
struct ReferencePoint {
  /// Index of the frame the point is attached to.
  int frame = -1;
  /// Offset of the point in that frame.
  Vec3 offset = Vec3::Zero();
};

/// Immutable description of one arm type: kinematics, limits, home, reference points, the exact
/// collision model (one convex polytope per link) and its conservative capsules. Built from the
/// YAML that `python -m armada.fit_capsules` writes.
class ArmModel {
 public:
  /// The UR5 model shipped with armada (configs/robot/ur5.yaml, embedded at build time).
  static const ArmModel& ur5();
  /// Loads a model from a YAML file. Throws std::invalid_argument on a malformed model.
  static ArmModel from_yaml_file(const std::string& path);
  /// Loads a model from YAML text. Throws std::invalid_argument on a malformed model.
  static ArmModel from_yaml_string(const std::string& text);

  /// Model name ("ur5").
  const std::string& name() const { return name_; }
  /// Frames in topological order: frame 0 is the root, every parent precedes its children.
  const std::vector<FrameSpec>& frames() const { return frames_; }
  /// The revolute joints in chain order.
  const std::vector<JointSpec>& joints() const { return joints_; }
  /// Collision capsules, grouped by frame in frame order. They contain the convex polytopes.
  const std::vector<CapsuleSpec>& capsules() const { return capsules_; }
  /// The exact collision geometry: one convex polytope per frame with geometry, in frame order
  /// (empty for a model given as capsules only).
  const std::vector<ConvexSpec>& convexes() const { return convexes_; }
  /// Index into convexes() of a frame's polytope, or -1 when the frame has none.
  int convex_of_frame(int frame) const { return convex_of_frame_[frame]; }
  /// Reference points (the 10 "link positions" of the observation for the UR5).
  const std::vector<ReferencePoint>& reference_points() const { return reference_points_; }
  /// Frame pairs never checked for self collision (adjacent, or always in contact).
  const std::vector<std::pair<int, int>>& excluded_pairs() const { return excluded_pairs_; }
  /// Self pairs the model proves can never touch (see fit_capsules.never_in_contact): checked by
  /// the exact backend like any other, skipped by the capsule broad phase, whose conservative
  /// capsules might overlap where the links cannot.
  const std::vector<std::pair<int, int>>& never_in_contact() const { return never_in_contact_; }
  /// True when frames a and b can never touch (listed in never_in_contact).
  bool is_never_in_contact(int a, int b) const;
  /// Self pairs the capsule model alone (the "capsules", "fcl" and "bullet" backends) skips:
  /// their capsules touch at home, as MoveIt's setup assistant excludes such pairs. The exact
  /// geometry (the "native" and "exact" backends) checks them.
  const std::vector<std::pair<int, int>>& capsule_excluded_pairs() const { return capsule_excluded_; }
  /// True when frames a and b are listed in capsule_excluded_pairs.
  bool is_capsule_excluded_pair(int a, int b) const;
  /// Frames never checked against the ground (they cannot move relative to it).
  const std::vector<int>& ground_excluded() const { return ground_excluded_; }
  /// Height of the ground plane in the base frame (the original used -0.01 m).
  double ground_height() const { return ground_height_; }
  /// Index of the end-effector frame.
  int end_effector() const { return end_effector_; }
  /// Frames up to the last one carrying a capsule: what collision checking needs from FK.
  int collision_frame_count() const { return collision_frames_; }
  /// Index of a frame by name, or -1.
  int frame_index(const std::string& name) const;
  /// Home configuration.
  const JointVector& home() const { return home_; }
  /// Lower joint limits.
  const JointVector& lower() const { return lower_; }
  /// Upper joint limits.
  const JointVector& upper() const { return upper_; }
  /// Joint velocity limits (rad/s).
  const JointVector& velocity_limits() const { return velocity_; }
  /// An upper bound on the distance from the base origin to any point of any capsule, in any
  /// configuration (the broad phase uses twice this).
  double reach() const { return reach_; }
  /// True when frames a and b are never checked against each other for self collision.
  bool is_excluded_pair(int a, int b) const;
  /// The frame pairs (a < b) the exact geometry checks for self collision: every pair of frames
  /// with a convex polytope that is not excluded (for the UR5 the original's 21).
  const std::vector<std::pair<int, int>>& self_collision_pairs() const { return self_collision_pairs_; }
  /// True when every entry of q is finite and within the joint limits.
  bool within_limits(const JointVector& q) const;
  /// A copy whose every body is grown by `margin` metres (capsule radii and polytope margins
  /// alike): two of its bodies touch where the original's come within 2 * margin. With
  /// `between_arms_only`, the copy checks no self pair and no link against the ground, so that a
  /// team of it collides only where two arms come within 2 * margin (make_clearance_checker).
  /// Throws std::invalid_argument for a negative or non-finite margin.
  ArmModel inflated(double margin, bool between_arms_only = false) const;
  /// A hash of what decides self collisions (frames, joints, polytopes and their margins, self
  /// pairs): equal models share caches keyed by it (the checker's joint-space bounds).
  std::uint64_t geometry_hash() const { return geometry_hash_; }

 private:
  void finalize();

  std::string name_;
  std::vector<FrameSpec> frames_;
  std::vector<JointSpec> joints_;
  std::vector<CapsuleSpec> capsules_;
  std::vector<ConvexSpec> convexes_;
  std::vector<int> convex_of_frame_;
  std::vector<ReferencePoint> reference_points_;
  std::vector<std::pair<int, int>> excluded_pairs_;
  std::vector<int> ground_excluded_;
  std::vector<char> excluded_matrix_;
  std::vector<std::pair<int, int>> never_in_contact_;
  std::vector<char> apart_matrix_;
  std::vector<std::pair<int, int>> capsule_excluded_;
  std::vector<std::pair<int, int>> self_collision_pairs_;
  std::vector<char> capsule_excluded_matrix_;
  double ground_height_ = -0.01;
  int end_effector_ = -1;
  int collision_frames_ = 0;
  double reach_ = 0;
  std::uint64_t geometry_hash_ = 0;
  JointVector home_, lower_, upper_, velocity_;
};

/// Mutable kinematic state of one arm: the world transform of every frame after
/// forward_kinematics. One per thread or env; the model is shared.
struct ArmData {
  /// World transform of each frame, in the model's frame order.
  std::vector<Transform> frames;
  /// Sizes the buffers for a model.
  explicit ArmData(const ArmModel& model) : frames(model.frames().size()) {}
};

/// Computes the world transform of every frame of an arm whose base is at `base` (no allocation).
/// With `frame_count` > 0 only the first frame_count frames are computed.
void forward_kinematics(const ArmModel& model, const Transform& base, const JointVector& q,
                        ArmData& data, int frame_count = 0);

/// World pose of the end-effector frame.
Pose end_effector_pose(const ArmModel& model, const Transform& base, const JointVector& q);

/// Geometric Jacobian of the end effector in the world frame, from frames already computed by
/// forward_kinematics.
Jacobian end_effector_jacobian(const ArmModel& model, const ArmData& data);

/// Options of the damped-least-squares inverse kinematics.
struct IkOptions {
  /// Solve for the position only, ignoring orientation.
  bool position_only = false;
  /// Maximum number of iterations.
  int max_iterations = 200;
  /// Success when the position error is below this (m).
  double position_tolerance = 1e-4;
  /// Success when the orientation error is below this (rad).
  double orientation_tolerance = 1e-3;
  /// Damping of the least-squares step.
  double damping = 1e-2;
  /// Largest joint change per iteration (rad).
  double max_step = 0.5;
};

/// Outcome of inverse kinematics.
struct IkResult {
  /// The final configuration, always within the joint limits.
  JointVector q = JointVector::Zero();
  /// Whether both errors are within tolerance.
  bool success = false;
  /// Final end-effector position error (m).
  double position_error = 0;
  /// Final end-effector orientation error (rad), 0 when position_only.
  double orientation_error = 0;
  /// Iterations used.
  int iterations = 0;
};

/// Inverse kinematics of the end effector toward a world `target` pose, from `seed`, by damped
/// least squares with joint-limit clamping. Failure is reported in the result, not thrown.
IkResult inverse_kinematics(const ArmModel& model, const Transform& base, const Pose& target,
                            const JointVector& seed, const IkOptions& options = {});

}  // namespace armada
