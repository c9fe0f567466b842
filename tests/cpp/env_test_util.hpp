// Task builders shared by the env tests.
#pragma once

#include "armada/robot/arm_model.hpp"
#include "armada/task/task_sampler.hpp"

namespace armada::test {

/// A planar base pose at (x, y) with yaw.
inline Pose base_at(double x, double y, double yaw = 0) {
  Pose p;
  p << x, y, 0, 0, 0, std::sin(yaw / 2), std::cos(yaw / 2);
  return p;
}

/// A static task with the given bases, start and goal; targets are FK(goal).
inline Task make_task(const std::vector<Pose>& bases, const TeamConfiguration& start, const TeamConfiguration& goal) {
  Task t;
  t.base_poses = bases;
  t.start = start;
  t.goal = goal;
  t.goal_end = goal;
  for (size_t i = 0; i < bases.size(); ++i) {
    t.target_poses.push_back(end_effector_pose(ArmModel::ur5(), pose_to_transform(bases[i]), goal.row(i).transpose()));
  }
  t.valid = true;
  return t;
}

/// Every one of n arms at the joint vector q.
inline TeamConfiguration same(int n, const JointVector& q) {
  TeamConfiguration Q(n, kDof);
  for (int i = 0; i < n; ++i) Q.row(i) = q.transpose();
  return Q;
}

/// Every arm at home.
inline TeamConfiguration at_home(int n) { return same(n, ArmModel::ur5().home()); }

}  // namespace armada::test
