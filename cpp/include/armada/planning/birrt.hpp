// The centralized expert of the paper (section 4.4): bidirectional RRT (RRT-Connect) in the
// composite joint space of a whole team.
//
// J. J. Kuffner and S. M. LaValle, "RRT-Connect: An efficient approach to single-query path
// planning", ICRA 2000.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "armada/collision/collision_checker.hpp"

namespace armada {

/// Options of the BiRRT expert (defaults: the paper's; configs/expert/default.yaml).
struct BiRRTOptions {
  /// Random samples drawn before giving up (the paper's cap is 4000).
  int max_iterations = 4000;
  /// Edges are collision-checked at this max-norm joint resolution (rad).
  double resolution = 0.05;
  /// Longest tree extension (Euclidean, rad, composite space). 0 takes OMPL's default, 0.2 times
  /// the diagonal of the joint-limit box (5.8 rad for one UR5, 11.5 for four), with which
  /// nearly every extension toward a random sample collides in these tight layouts.
  double range = 1.0;
  /// Try the straight edge start -> goal before growing trees.
  bool try_direct = true;
  /// Shorten the found path by random shortcutting (each shortcut edge checked at `resolution`).
  bool shortcut = false;
  /// Shortcut attempts when shortcutting is on.
  int shortcut_iterations = 200;
  /// Keep at least this gap (m) between arms along the path (make_clearance_checker); self pairs
  /// and the ground keep the exact geometry. A start or goal with arms closer than this is
  /// "invalid". 0: the exact geometry only.
  double clearance = 0;
  /// Searches per query: plan() runs up to this many (each continuing the random stream, each
  /// shortcut when shortcutting is on) and returns the shortest solved path, so that the
  /// expert's paths come closer to one canonical, shortest answer. It stops early at a direct
  /// start-goal edge (no path is shorter) and after an invalid start or goal. The result's
  /// iterations, collision_checks and seconds add up every search; time_limit applies to each.
  int attempts = 1;
  /// With attempts > 1 and a positive value, the searches are ranked by a priority-weighted
  /// length instead of the composite length: sum over arms of (1 + arm_priority * rank_i) times
  /// arm i's own joint-space path length, where rank_i in [0, 1] orders the arms by their
  /// joint-space distance from start to goal (0 for the shortest move, 1 for the longest; equal
  /// distances share a rank). Of paths of about one length, the one in which the arms with the
  /// farthest to go move most directly (and the others give way) wins: a convention the same for
  /// every task, which a decentralized clone can pick up, where a randomized planner breaks the
  /// symmetry between arms anew each time. 0: the shortest composite path.
  double arm_priority = 0;
  /// Seed of the planner's random stream (each plan() call continues it).
  std::uint64_t seed = 0;
};

/// Outcome of one planning query.
struct PlanResult {
  /// Whether a collision-free path was found.
  bool success = false;
  /// "solved", "invalid start", "invalid goal", "iteration limit" or "time limit".
  std::string status;
  /// Waypoints (waypoints x num_arms x 6, row-major); the first is exactly the start and the last
  /// exactly the goal; every edge is collision-free at the planner's resolution.
  std::vector<double> path;
  /// Number of waypoints in `path`.
  int waypoints = 0;
  /// Random samples drawn.
  int iterations = 0;
  /// Composite collision checks made (edges count every sample).
  long long collision_checks = 0;
  /// Wall time of the query (s), shortcutting included.
  double seconds = 0;
  /// Euclidean joint-space length of the returned path (rad).
  double path_length = 0;
  /// Length before shortcutting (equal to path_length when shortcutting is off).
  double raw_path_length = 0;
  /// Nodes in both trees when the query ended.
  int tree_nodes = 0;
};

/// A BiRRT planner bound to one team. Not thread-safe: make one per thread.
class BiRRT {
 public:
  virtual ~BiRRT() = default;
  /// Plans from start to goal (num_arms x 6 each); time_limit <= 0 means no limit besides the
  /// iteration cap. Failure is reported in the result.
  virtual PlanResult plan(const TeamConfiguration& start, const TeamConfiguration& goal, double time_limit = 0) = 0;
  /// "native" or "ompl".
  virtual const char* backend() const = 0;
  /// The checker this planner validates states and edges with: its own native checker (with
  /// BiRRTOptions::clearance > 0, the clearance checker). Callers may query it between plans,
  /// for example to post-process a path without building a checker of their own; its counters
  /// then count those queries too.
  virtual CollisionChecker& checker() = 0;
  /// The options in force (range resolved).
  const BiRRTOptions& options() const { return options_; }

 protected:
  explicit BiRRT(const BiRRTOptions& options) : options_(options) {}
  BiRRTOptions options_;
};

/// Backends compiled in: "native" always, "ompl" when OMPL was found.
std::vector<std::string> available_planner_backends();

/// Makes a planner: "native" (the same algorithm with preallocated trees and brute-force nearest
/// neighbours, no allocation per query once warm) or "ompl" (ompl::geometric::RRTConnect with the
/// project's checker as state validity checker and motion validator). The planner checks
/// collisions with a native checker of its own. Throws std::invalid_argument for an unknown or
/// missing backend or bad options.
std::unique_ptr<BiRRT> make_birrt(const Team& team, const BiRRTOptions& options = {},
                                  const std::string& backend = "native");

/// Euclidean joint-space length of a path (waypoints x dof, row-major).
double path_length(const std::vector<double>& path, int dof);

/// Random shortcutting: `iterations` times, pick two waypoints and replace what lies between
/// them by the straight edge when that edge is collision-free at `resolution`. Keeps the ends.
void shortcut_path(CollisionChecker& checker, std::vector<double>& path, int dof, int iterations,
                   double resolution, std::uint64_t seed);

}  // namespace armada
