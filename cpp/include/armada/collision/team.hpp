// A team of arms of one model at fixed base poses, and its per-thread kinematic data.
#pragma once

#include <vector>

#include "armada/robot/arm_model.hpp"

namespace armada {

/// Immutable layout of a multi-arm team: one arm model, n base poses.
class Team {
 public:
  /// A team of `base_poses.size()` arms of `model` (not owned; must outlive the team).
  /// Throws std::invalid_argument for an empty team or a bad pose.
  Team(const ArmModel& model, const std::vector<Pose>& base_poses);
  /// A team of UR5 arms.
  explicit Team(const std::vector<Pose>& base_poses) : Team(ArmModel::ur5(), base_poses) {}

  /// The arm model shared by every arm.
  const ArmModel& model() const { return *model_; }
  /// Number of arms.
  int size() const { return static_cast<int>(bases_.size()); }
  /// Base transform of arm i.
  const Transform& base(int i) const { return bases_[i]; }
  /// Base pose of arm i as given.
  const Pose& base_pose(int i) const { return poses_[i]; }
  /// Degrees of freedom of the composite configuration (6 per arm).
  int dof() const { return kDof * size(); }
  /// True when arms i and j may touch: their bases are within twice the model's reach.
  bool may_interact(int i, int j) const { return interact_[i * size() + j] != 0; }

 private:
  const ArmModel* model_;
  std::vector<Pose> poses_;
  std::vector<Transform> bases_;
  std::vector<char> interact_;
};

/// A composite configuration: row i is the joint vector of arm i.
using TeamConfiguration = Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor>;

}  // namespace armada
