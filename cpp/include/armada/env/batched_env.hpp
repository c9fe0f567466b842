// Many multi-arm envs stepped at once on a thread pool, into buffers allocated up front
// (the pool of the envpool pattern: spec = EnvConfig + BatchedEnvOptions, env = EnvData).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <utility>
#include <vector>

#include "armada/env/curriculum.hpp"
#include "armada/env/multi_arm_env.hpp"
#include "armada/env/task_source.hpp"
#include "armada/env/thread_pool.hpp"

namespace armada {

/// Options of a batched env.
struct BatchedEnvOptions {
  /// Number of envs stepped together.
  int num_envs = 1;
  /// Arm slots per env in the output buffers; 0 takes the task source's largest arm count.
  int max_arms = 0;
  /// Threads that step the envs (the caller included); 0 means the hardware concurrency.
  int threads = 1;
  /// Gymnasium 1.x NEXT_STEP autoreset: the step after an env finishes resets it (its action
  /// is ignored, its reward is 0 and its done flags are false). Off: finished envs stay
  /// finished until reset_env.
  bool autoreset = true;
  /// Take tasks of a bounded source in order (0, 1, 2, ..., wrapping around) instead of at
  /// random; resets are assigned in env order, so the result is deterministic.
  bool sequential = false;
};

/// A batch of envs with one task source. Buffers are laid out env-major with `max_arms`
/// slots per env; slots past an env's arm count hold zeros (lengths 0). All buffers are
/// rewritten by reset and step.
class BatchedEnv {
 public:
  /// Throws std::invalid_argument for bad options, a bad config or an empty source.
  BatchedEnv(const EnvConfig& config, std::shared_ptr<const TaskSource> tasks, const BatchedEnvOptions& options);

  /// Resets every env: env e's random stream is seeded from (seed, e).
  void reset(std::uint64_t seed);
  /// Resets env e, reseeding its stream from (seed, e) when a seed is given.
  void reset_env(int e, std::optional<std::uint64_t> seed = std::nullopt);
  /// Resets env e onto a given task (for evaluation); the source is not consulted.
  void reset_env_with_task(int e, const Task& task);
  /// Steps every env: `actions` is num_envs x max_arms x 6 (slots past an env's arm count
  /// are ignored). Finished envs are reset instead when autoreset is on.
  void step(const double* actions);

  /// Number of envs.
  int num_envs() const { return options_.num_envs; }
  /// Arm slots per env.
  int max_arms() const { return max_arms_; }
  /// The env model shared by all envs.
  const EnvModel& model() const { return model_; }
  /// The state of env e.
  const EnvData& data(int e) const { return envs_[e]; }
  /// The curriculum, when the config enables it.
  const Curriculum* curriculum() const { return curriculum_ ? &*curriculum_ : nullptr; }
  /// Sets the curriculum level (for resuming) and applies its tolerances to every env.
  void set_curriculum_level(int level);
  /// Episodes finished so far (terminated or truncated).
  long long episodes_finished() const { return episodes_finished_; }
  /// Collision queries of every env so far, how many of them ran an exact test (the native
  /// backend's confirmations; see CollisionChecker::exact_queries) and how many a GJK search.
  std::array<long long, 3> collision_queries() const;

  /// Observations: num_envs x max_arms x max_arms x 107 floats (see observation.hpp).
  float* observations() { return observations_.data(); }
  /// Sequence length of every arm slot (0 for empty slots): num_envs x max_arms.
  std::int32_t* lengths() { return lengths_.data(); }
  /// Arm count of every env: num_envs.
  std::int32_t* num_arms() { return num_arms_.data(); }
  /// Per-arm rewards of the latest step: num_envs x max_arms.
  double* rewards() { return rewards_.data(); }
  /// Episode ended by collision or success (num_envs).
  std::uint8_t* terminated() { return terminated_.data(); }
  /// Episode hit the step limit (num_envs).
  std::uint8_t* truncated() { return truncated_.data(); }
  /// Every arm reached its target with no collision (num_envs).
  std::uint8_t* success() { return success_.data(); }
  /// Per-arm collision flags at the latest evaluated substep: num_envs x max_arms.
  std::uint8_t* collided() { return collided_.data(); }
  /// Per-arm within-tolerance flags at the latest evaluated substep: num_envs x max_arms.
  std::uint8_t* reached() { return reached_.data(); }
  /// Per-arm end-effector position error (m): num_envs x max_arms.
  double* position_error() { return position_error_.data(); }
  /// Per-arm end-effector orientation error (rad): num_envs x max_arms.
  double* orientation_error() { return orientation_error_.data(); }
  /// Actions taken in each env's current episode (num_envs).
  std::int32_t* episode_steps() { return episode_steps_.data(); }
  /// Index of each env's task in a bounded source, or its key for the sampler (num_envs).
  std::uint64_t* task_keys() { return task_keys_.data(); }
  /// World joint positions: num_envs x max_arms x 6.
  double* joint_positions() { return joint_positions_.data(); }
  /// World end-effector poses: num_envs x max_arms x 7.
  double* ee_poses() { return ee_poses_.data(); }
  /// World target poses: num_envs x max_arms x 7.
  double* target_poses() { return target_poses_.data(); }
  /// World base poses: num_envs x max_arms x 7.
  double* base_poses() { return base_poses_.data(); }
  /// The composite configuration whose end effectors are the current targets: the task's goal,
  /// or for dynamic targets the current point of goal -> goal_end (num_envs x max_arms x 6).
  double* goal_configurations() { return goal_configurations_.data(); }

 private:
  void start_episode(int e, const Task* task);
  void write_outputs(int e, bool after_reset);
  void apply_tolerances(EnvData& d) const;

  EnvModel model_;
  std::shared_ptr<const TaskSource> tasks_;
  BatchedEnvOptions options_;
  int max_arms_ = 0;
  ThreadPool pool_;
  std::vector<EnvData> envs_;
  std::vector<std::mt19937_64> rngs_;
  std::vector<Task> task_scratch_;
  std::vector<char> needs_reset_;
  std::optional<Curriculum> curriculum_;
  long long next_sequential_ = 0;
  long long episodes_finished_ = 0;

  std::vector<float> observations_;
  std::vector<std::int32_t> lengths_, num_arms_, episode_steps_;
  std::vector<double> rewards_, position_error_, orientation_error_;
  std::vector<std::uint8_t> terminated_, truncated_, success_, collided_, reached_;
  std::vector<std::uint64_t> task_keys_;
  std::vector<double> joint_positions_, ee_poses_, target_poses_, base_poses_, goal_configurations_;
};

}  // namespace armada
