// From a planned joint-space path to the env actions that execute it (paper section 4.4).
#pragma once

#include <vector>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/multi_arm_env.hpp"

namespace armada {

/// Options of the path -> action conversion.
struct ExpertActionOptions {
  /// Interior waypoints where the path turns by less than this angle (rad) are dropped.
  double angle_tolerance = 0.01;
  /// Largest joint step of an action (rad, every joint).
  double max_step = 0.5;
};

/// Drops the interior waypoints of a path (waypoints x dof, row-major) where the direction
/// changes by less than angle_tolerance, and repeated waypoints. Keeps both ends. With a
/// checker, a waypoint is dropped only when the edge that replaces it is collision-free at
/// `resolution`, so a collision-free path stays collision-free.
std::vector<double> decimate_path(const std::vector<double>& path, int dof, double angle_tolerance,
                                  CollisionChecker* checker = nullptr, double resolution = 0.05);

/// Actions (steps x num_arms x 6, row-major) that drive the env along the decimated path from
/// its first waypoint to its last, exactly: each action's joint target lies on the current
/// segment's line, chosen with the env's own joint dynamics (joint_substep) so that the step
/// ends at the waypoint when it can be reached within max_step, and otherwise moves as far
/// along the segment as max_step allows. Because every target is on the segment and no joint
/// hits its velocity limit (checked: kp * max_step must not exceed any velocity limit times
/// substep_dt), the joints move along the planned edges themselves, so an edge that the
/// planner checked stays collision-free in execution. Throws std::invalid_argument for a
/// max_step the dynamics cannot follow straight, or a malformed path.
std::vector<double> path_to_actions(const EnvModel& model, const std::vector<double>& path, int num_arms,
                                    const ExpertActionOptions& options = {});

}  // namespace armada
