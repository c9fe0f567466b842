#include "armada/robot/transform.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace armada {

Mat3 rpy_to_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

Transform pose_to_transform(const Pose& pose, double tolerance) {
  if (!pose.allFinite()) {
    throw std::invalid_argument("expected a finite pose [x, y, z, qx, qy, qz, qw], got NaN or inf");
  }
  const double norm = pose.tail<4>().norm();
  if (std::abs(norm - 1.0) > tolerance) {
    std::ostringstream msg;
    msg << "expected a unit quaternion (qx, qy, qz, qw) in the pose, got one of norm " << norm;
    throw std::invalid_argument(msg.str());
  }
  const Eigen::Quaterniond q(pose[6] / norm, pose[3] / norm, pose[4] / norm, pose[5] / norm);
  return {q.toRotationMatrix(), pose.head<3>()};
}

Pose transform_to_pose(const Transform& T) {
  Eigen::Quaterniond q(T.R);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  Pose p;
  p << T.t, q.x(), q.y(), q.z(), q.w();
  return p;
}

double rotation_angle_between(const Mat3& a, const Mat3& b) {
  const Eigen::Quaterniond qa(a), qb(b);
  const double d = std::min(1.0, std::abs(qa.normalized().dot(qb.normalized())));
  return 2.0 * std::acos(d);
}

}  // namespace armada
