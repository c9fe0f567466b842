// Rigid transforms and the (x, y, z, qx, qy, qz, qw) pose convention used everywhere in armada.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace armada {

/// A 3-vector in metres or radians.
using Vec3 = Eigen::Vector3d;
/// A 3x3 rotation matrix.
using Mat3 = Eigen::Matrix3d;
/// A pose [x, y, z, qx, qy, qz, qw]: position then unit quaternion, xyzw order.
using Pose = Eigen::Matrix<double, 7, 1>;

/// A rigid transform p_parent = R * p_child + t, kept as rotation matrix and translation for speed.
struct Transform {
  /// Rotation of the child frame in the parent frame.
  Mat3 R = Mat3::Identity();
  /// Origin of the child frame in the parent frame.
  Vec3 t = Vec3::Zero();

  /// Composition: (this * other) maps other's child frame into this transform's parent frame.
  Transform operator*(const Transform& other) const { return {R * other.R, R * other.t + t}; }
  /// Maps a point of the child frame into the parent frame.
  Vec3 apply(const Vec3& p) const { return R * p + t; }
  /// The inverse transform.
  Transform inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
  /// The identity transform.
  static Transform identity() { return {}; }
};

/// Rotation of URDF roll-pitch-yaw angles (fixed axes: x by roll, then y by pitch, then z by yaw).
Mat3 rpy_to_matrix(const Vec3& rpy);

/// Transform of a pose [x, y, z, qx, qy, qz, qw]. Throws std::invalid_argument when the quaternion
/// is not unit within `tolerance` or any entry is not finite; the quaternion is renormalised.
Transform pose_to_transform(const Pose& pose, double tolerance = 1e-6);

/// Pose [x, y, z, qx, qy, qz, qw] of a transform, with qw >= 0.
Pose transform_to_pose(const Transform& T);

/// Angle 2*acos|<qa, qb>| in radians between two rotations, in [0, pi].
double rotation_angle_between(const Mat3& a, const Mat3& b);

}  // namespace armada
