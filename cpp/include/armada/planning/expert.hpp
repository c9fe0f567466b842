// Expert demonstrations: BiRRT plans for a batch of tasks, converted to env actions and
// executed through the env, on a thread pool.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "armada/env/task_source.hpp"
#include "armada/planning/birrt.hpp"
#include "armada/planning/expert_actions.hpp"

namespace armada {

/// Options of expert demonstration runs.
struct ExpertOptions {
  /// Planner backend: "native" or "ompl".
  std::string backend = "native";
  /// Planner options; task i is planned with seed task_seed(birrt.seed, i). With
  /// birrt.clearance > 0, a task whose plan with the clearance fails (a start or goal with arms
  /// closer than it, or the iteration cap) is planned again without it.
  BiRRTOptions birrt;
  /// Path -> action conversion.
  ExpertActionOptions actions;
  /// Also execute the actions through the env (from the task's start, static targets) and
  /// record the outcome.
  bool execute = true;
  /// When an executed demonstration collides (the env checks every substep, finer than the
  /// planner's edge resolution), plan once more at this finer resolution; 0 disables.
  double retry_resolution = 0.01;
};

/// The expert's demonstration for one task.
struct ExpertDemo {
  /// Key of the task in its source (the task index of a list).
  std::uint64_t task_key = 0;
  /// Arms of the task.
  int num_arms = 0;
  /// The planning outcome (path: the planner's path, shortcut when enabled).
  PlanResult plan;
  /// The decimated path the actions follow (waypoints x num_arms x 6); empty on failure.
  std::vector<double> waypoints;
  /// The env actions (steps x num_arms x 6); empty on failure.
  std::vector<double> actions;
  /// Whether the actions were executed through the env.
  bool executed = false;
  /// Execution ended with every arm within tolerance and no collision.
  bool reached = false;
  /// Execution collided.
  bool collided = false;
  /// Env steps the execution took.
  int steps = 0;
  /// The demonstration was replanned at the retry resolution after a colliding execution.
  bool retried = false;
  /// The path keeps birrt.clearance between arms (false: planned without it, or clearance 0).
  bool cleared = false;
};

/// Plans (and, with options.execute, executes) the tasks `keys` of a source on `threads`
/// threads (0: all cores). Results are in key order and identical for any thread count.
std::vector<ExpertDemo> plan_experts(const TaskSource& tasks, const std::vector<std::uint64_t>& keys,
                                     const EnvConfig& env_config, const ExpertOptions& options, int threads);

}  // namespace armada
