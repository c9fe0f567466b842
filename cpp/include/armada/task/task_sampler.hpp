// The multi-arm task generator of the paper (section 4.1) and its difficulty measure.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "armada/collision/team.hpp"

namespace armada {

/// Options of the task sampler (defaults: the original implementation's numbers).
struct TaskSamplerOptions {
  /// Bases by a random walk with steps U(-base_step, base_step)^2 m.
  double base_step = 1.0;
  /// Every pair of bases farther apart than this (m).
  double min_base_distance = 0.3;
  /// Radius of each arm's workspace hemisphere (m); targets lie within it.
  double workspace_radius = 0.85;
  /// Dynamic targets move at U(min_speed, max_speed) m/s.
  double min_speed = 0.01;
  /// See min_speed.
  double max_speed = 0.15;
  /// Whole configuration sets tried per task before the layout is resampled.
  int attempts_per_layout = 50;
  /// Layouts tried per task before giving up (the result then reports failure).
  int max_layouts = 200;
  /// Grid points per axis of the difficulty integration (error < 0.005 at 40, see tests).
  int difficulty_grid = 40;
  /// IK iterations toward each random point.
  int ik_iterations = 100;
  /// Each IK starts from home + U(-ik_seed_spread, ik_seed_spread) rad per joint (clamped to the
  /// joint limits); 0, the original's, starts every IK at home, so that start and goal share
  /// home's IK branch. Larger spreads give other branches of the same target points.
  double ik_seed_spread = 0.0;
  /// How the bases are placed: "random" (the paper's random walk, base_step and
  /// min_base_distance), or a workcell's regular layout (see workcell_layout): "line", "rows"
  /// (facing rows), "grid" or "ring".
  std::string layout = "random";
  /// Workcell layouts: distance between neighbouring bases (m), at least min_base_distance.
  double spacing = 0.8;
  /// Workcell layouts: rows of bases ("rows": default 2, "grid": default the fewest for
  /// `columns`; "line": 1); 0 for the default.
  int rows = 0;
  /// Workcell layouts: bases per row ("line", "rows", "grid"; 0: as many as the arms need,
  /// "grid" near square); with both rows and columns set, the cell holds rows x columns arms.
  int columns = 0;
  /// Workcell layouts: every start and target point of an arm that has neighbours within two
  /// workspace radii lies within a neighbour's workspace too (the shared space), so that the
  /// arms must plan round each other.
  bool shared_targets = true;
};

/// Whether options.layout names a workcell layout ("line", "rows", "grid", "ring"); throws
/// std::invalid_argument naming the choices for an unknown name.
bool is_workcell(const TaskSamplerOptions& options);

/// Checks that a layout can hold `num_arms` arms before any sampling: the layout's name, the
/// spacing against min_base_distance, rows and columns against the layout and the arm count
/// (and that ik_seed_spread is a finite number >= 0).
/// Throws std::invalid_argument saying why not.
void check_layout(int num_arms, const TaskSamplerOptions& options);

/// A workcell's bases, centred on the origin, all on z = 0, neighbours `spacing` apart:
/// "line" along x, yaw 0; "rows": rows along x, `spacing` apart in y, even rows facing +y and
/// odd rows -y (so that neighbouring rows face each other); "grid": rows along x, yaw 0; "ring":
/// a circle whose chord between neighbours is `spacing`, each base facing the centre. Filled
/// row by row. Throws as check_layout.
std::vector<Pose> workcell_layout(int num_arms, const TaskSamplerOptions& options);

/// One task: bases, start, goal (and the goal path's end for moving targets), target poses.
struct Task {
  /// Base poses (n).
  std::vector<Pose> base_poses;
  /// Start configuration (n x 6).
  TeamConfiguration start;
  /// Goal configuration (n x 6); the targets are its end-effector poses.
  TeamConfiguration goal;
  /// For dynamic tasks, the end of the targets' path (targets move from FK(goal) to FK(goal_end)).
  TeamConfiguration goal_end;
  /// End-effector target poses FK(goal) (n).
  std::vector<Pose> target_poses;
  /// Target speed (m/s); 0 for static tasks.
  double speed = 0;
  /// Max over arms of the fraction of its workspace hemisphere inside other arms' spheres.
  double difficulty = 0;
  /// Whether sampling succeeded (false: the options admit no valid task quickly).
  bool valid = false;
};

/// Bases by the paper's random walk: steps U(-base_step, base_step)^2 m from the previous base,
/// every pair more than min_base_distance apart, yaw U(0, 2 pi), all on z = 0. Returns false
/// (after 1000 n draws) when no such layout is found.
bool random_walk_layout(int num_arms, const TaskSamplerOptions& options, std::mt19937_64& rng,
                        std::vector<Pose>& base_poses);

/// Samples one task with n arms from its own seed (deterministic for a given seed). With a
/// workcell layout the bases are fixed, and each configuration is drawn arm by arm, each arm's
/// rejected until it is free of the arms drawn before it (whole-set rejection, as the random
/// layout uses, would almost never succeed for tens of arms).
Task sample_task(const ArmModel& model, int num_arms, bool dynamic, std::uint64_t seed,
                 const TaskSamplerOptions& options = {});

/// The seed of task `index` of a data set generated with `seed` (SplitMix64 of both), so task
/// i is the same whatever the thread count or chunking.
std::uint64_t task_seed(std::uint64_t seed, std::uint64_t index);

/// Difficulty of a layout: the max over arms of the fraction of the arm's upper workspace
/// hemisphere (radius r) that lies inside any other arm's sphere of radius r, integrated on a
/// grid of `grid` points per axis.
double layout_difficulty(const std::vector<Pose>& base_poses, double radius, int grid);

/// Samples tasks first..first+count-1 of a data set, arm counts cycling from arms_min to
/// arms_max by index, on `threads` threads (0: hardware concurrency). Task i depends only on
/// (seed, i), so results are identical for any thread count and any chunking.
std::vector<Task> sample_tasks(const ArmModel& model, std::uint64_t first, std::uint64_t count, int arms_min,
                               int arms_max, bool dynamic, std::uint64_t seed, int threads,
                               const TaskSamplerOptions& options = {});

}  // namespace armada
