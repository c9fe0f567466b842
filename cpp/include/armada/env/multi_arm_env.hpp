// One multi-arm reaching environment (paper sections 4.2-4.3), in the Model / Data split:
// EnvModel is immutable and shared by every env and thread, EnvData is one episode's state.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/env_config.hpp"
#include "armada/env/observation.hpp"
#include "armada/task/task_sampler.hpp"

namespace armada {

/// The immutable part of an environment: the arm model and the config.
struct EnvModel {
  /// The arm model of every arm (not owned; must outlive the model).
  const ArmModel* arm = nullptr;
  /// Step semantics, rewards and tolerances.
  EnvConfig config;
  /// An env model of UR5 arms. Validates the config (std::invalid_argument).
  explicit EnvModel(const EnvConfig& config = {}, const ArmModel& arm = ArmModel::ur5());
};

/// What one step did, for the env as a whole (the per-arm parts live in EnvData).
struct StepOutcome {
  /// The episode ended: a collision, or every arm within tolerance (success).
  bool terminated = false;
  /// The episode hit max_steps without terminating.
  bool truncated = false;
  /// Every arm was within tolerance at some substep, with no collision up to then.
  bool success = false;
  /// Some arm collided at some substep of this step.
  bool collided = false;
};

/// The mutable state of one env: the episode's team and task, joint state, targets and the
/// per-arm results of the latest step. reset() sizes it; step() allocates nothing.
struct EnvData {
  /// Number of arms of the current episode (0 before the first reset).
  int num_arms = 0;
  /// Actions taken in this episode.
  int steps = 0;
  /// The episode has ended (terminated or truncated).
  bool done = false;
  /// The task of the current episode.
  Task task;
  /// The team of the current episode and its collision checker.
  std::unique_ptr<Team> team;
  /// Collision checker of the team (the config's backend).
  std::unique_ptr<CollisionChecker> checker;
  /// Collision queries of the checkers of earlier episodes, and how many of them ran an exact
  /// test and a GJK search (CollisionChecker::checks, exact_queries and gjk_queries; add the
  /// current checker's for totals).
  long long past_checks = 0, past_exact_queries = 0, past_gjk_queries = 0;
  /// Joint positions now and before the latest step (n x 6).
  TeamConfiguration q, q_prev;
  /// Joint targets of the latest action (n x 6).
  TeamConfiguration joint_target;
  /// Scratch composite configuration for dynamic-target interpolation.
  TeamConfiguration q_interp;
  /// World end-effector transforms now and before the latest step.
  std::vector<Transform> ee, ee_prev;
  /// World end-effector transforms at the latest substep's reach test (from the checker's query).
  std::vector<Transform> ee_now;
  /// World target transforms now and before the latest step.
  std::vector<Transform> target, target_prev;
  /// World link positions (n x 10) now and before the latest step.
  std::vector<Vec3> links, links_prev;
  /// Base transforms and their inverses.
  std::vector<Transform> base, base_inv;
  /// For arm i, the arms it observes (sorted by decreasing base distance, i last): entries
  /// neighbours[i * capacity + k] for k < sequence_length[i].
  std::vector<int> neighbours;
  /// Length of each arm's observation sequence.
  std::vector<int> sequence_length;
  /// Row stride of `neighbours` (the arm capacity).
  int capacity = 0;
  /// Per-arm rewards of the latest step, summed over its substeps.
  std::vector<double> reward;
  /// Per-arm flags at the latest evaluated substep: in collision / within tolerance.
  std::vector<char> collided, reached;
  /// Per-arm position (m) and orientation (rad) errors at the latest evaluated substep.
  std::vector<double> position_error, orientation_error;
  /// Reach tolerances in force (the config's, or the curriculum level's).
  double position_tolerance = 0.02;
  /// See position_tolerance.
  double orientation_tolerance = 0.1;
  /// Per arm, the cosine of half the orientation error at the latest judged substep.
  std::vector<double> orientation_cos;
  /// cos(orientation_tolerance / 2), and the tolerance it was computed for.
  double cos_half_tolerance = 1, cos_half_tolerance_of = -1;
  /// Dynamic targets: cumulative end-effector path length (m) at evenly spaced progress values
  /// along goal -> goal_end, of the arm whose target travels farthest; empty for static tasks.
  std::vector<double> target_arc_length;
  /// Outcome of the latest step (returned again when a finished episode is stepped).
  StepOutcome last;
  /// Kinematic scratch.
  std::unique_ptr<ArmData> scratch;
  /// The configurations, verdicts and end-effector poses of the substeps a step checks in one
  /// batched query (CollisionChecker::batch_width of them).
  std::vector<double> substep_q;
  std::vector<Transform> substep_ee;
  std::unique_ptr<bool[]> substep_hit;
  int substep_hit_capacity = 0;
  /// Episodes begun (env_reset counts them): tells env_observe's cache one episode from the next.
  long long episode = 0;
  /// env_observe's latest elements (arm i's element k at (i * num_arms + k) * 107) and the
  /// episode and step they are of: the next step's t-1 fields are their t fields, and the base
  /// poses (and static targets) hold for the whole episode, so those are copied, not recomputed.
  struct ObservationCache {
    std::vector<float> elements;
    long long episode = -1;
    int steps = -1;
  };
  mutable ObservationCache observation_cache;
};

/// Starts an episode on `task`: builds the team and checker, sets q to task.start, computes
/// targets and the observation neighbourhoods. Throws std::invalid_argument for a task whose
/// sizes disagree or whose start is outside the joint limits.
void env_reset(const EnvModel& model, EnvData& data, const Task& task);

/// Applies one action per arm (`actions`: num_arms x 6 row-major, rad, clipped to the action
/// limit) over the config's substeps, evaluating collision and reach at each. Fills the per-arm
/// results in `data`. Stepping a finished episode is a no-op that returns done flags again.
/// Non-finite actions are treated as zero steps.
StepOutcome env_step(const EnvModel& model, EnvData& data, const double* actions);

/// One substep of the joint position control, as env_step applies it: q <- q + kp (target - q),
/// each joint's move clamped by its velocity limit times substep_dt, then q clamped to the
/// joint limits.
void joint_substep(const EnvModel& model, TeamConfiguration& q, const TeamConfiguration& target);

/// Writes every arm's observation sequence: arm i's element k at
/// out[(i * seq_capacity + k) * 107], zero-padded up to seq_capacity elements (seq_capacity >=
/// num_arms), and lengths[i] = its sequence length.
void env_observe(const EnvModel& model, const EnvData& data, float* out, int seq_capacity, std::int32_t* lengths);

/// A single env with its own model and data, for C++ users who step one env at a time.
class MultiArmEnv {
 public:
  /// An env of UR5 arms with this config.
  explicit MultiArmEnv(const EnvConfig& config = {}) : model_(config) {}
  /// Starts an episode (see env_reset).
  void reset(const Task& task) { env_reset(model_, data_, task); }
  /// Steps the episode (see env_step); `actions` is num_arms x 6.
  StepOutcome step(const TeamConfiguration& actions);
  /// The observation of every arm: (num_arms * num_arms) x 107 floats and the lengths.
  void observe(std::vector<float>& out, std::vector<std::int32_t>& lengths) const;
  /// The immutable model.
  const EnvModel& model() const { return model_; }
  /// The episode state.
  const EnvData& data() const { return data_; }

 private:
  EnvModel model_;
  EnvData data_;
};

}  // namespace armada
