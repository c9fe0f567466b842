#include "armada/env/batched_env.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace armada {

BatchedEnv::BatchedEnv(const EnvConfig& config, std::shared_ptr<const TaskSource> tasks,
                       const BatchedEnvOptions& options)
    : model_(config), tasks_(std::move(tasks)), options_(options), pool_(options.threads) {
  if (!tasks_) throw std::invalid_argument("batched env: expected a task source");
  if (tasks_->size() == 0) throw std::invalid_argument("batched env: expected a non-empty task source");
  if (options_.num_envs < 1) {
    throw std::invalid_argument("batched env: expected num_envs >= 1, got " + std::to_string(options_.num_envs));
  }
  if (options_.max_arms < 0) throw std::invalid_argument("batched env: expected max_arms >= 0");
  max_arms_ = options_.max_arms ? options_.max_arms : tasks_->max_arms();
  if (max_arms_ < tasks_->max_arms()) {
    throw std::invalid_argument("batched env: max_arms " + std::to_string(max_arms_) +
                                " is smaller than the source's largest team (" + std::to_string(tasks_->max_arms()) +
                                " arms)");
  }
  if (options_.sequential && tasks_->size() < 0) {
    throw std::invalid_argument("batched env: sequential order needs a bounded task source (a task list)");
  }
  if (config.curriculum.enabled) curriculum_.emplace(config.curriculum);

  const size_t E = options_.num_envs, A = max_arms_;
  envs_.resize(E);
  rngs_.resize(E);
  task_scratch_.resize(E);
  needs_reset_.assign(E, 0);
  observations_.assign(E * A * A * obs::kElementSize, 0.0f);
  lengths_.assign(E * A, 0);
  num_arms_.assign(E, 0);
  episode_steps_.assign(E, 0);
  rewards_.assign(E * A, 0.0);
  position_error_.assign(E * A, 0.0);
  orientation_error_.assign(E * A, 0.0);
  terminated_.assign(E, 0);
  truncated_.assign(E, 0);
  success_.assign(E, 0);
  collided_.assign(E * A, 0);
  reached_.assign(E * A, 0);
  task_keys_.assign(E, 0);
  joint_positions_.assign(E * A * kDof, 0.0);
  goal_configurations_.assign(E * A * kDof, 0.0);
  ee_poses_.assign(E * A * 7, 0.0);
  target_poses_.assign(E * A * 7, 0.0);
  base_poses_.assign(E * A * 7, 0.0);
}

void BatchedEnv::apply_tolerances(EnvData& d) const {
  if (curriculum_) {
    d.position_tolerance = curriculum_->tolerances().position_tolerance;
    d.orientation_tolerance = curriculum_->tolerances().orientation_tolerance;
  }
}

void BatchedEnv::set_curriculum_level(int level) {
  if (!curriculum_) throw std::logic_error("batched env: the config does not enable the curriculum");
  curriculum_->set_level(level);
  for (auto& d : envs_) apply_tolerances(d);
}

// Draws the key of env e's next task (called serially, so sequential order is deterministic).
static std::uint64_t next_key(const TaskSource& tasks, bool sequential, long long& next_sequential,
                              std::mt19937_64& rng) {
  const long long size = tasks.size();
  if (size < 0) return rng();
  if (sequential) return static_cast<std::uint64_t>(next_sequential++ % size);
  return rng() % static_cast<std::uint64_t>(size);
}

void BatchedEnv::start_episode(int e, const Task* task) {
  EnvData& d = envs_[e];
  if (task) {
    env_reset(model_, d, *task);
  } else {
    tasks_->get(task_keys_[e], task_scratch_[e]);
    env_reset(model_, d, task_scratch_[e]);
  }
  if (d.num_arms > max_arms_) {
    throw std::invalid_argument("batched env: a task has " + std::to_string(d.num_arms) + " arms, more than max_arms " +
                                std::to_string(max_arms_));
  }
  apply_tolerances(d);
  // Slots past the arm count stay zero for the whole episode.
  const size_t A = max_arms_;
  const size_t obs_per_env = A * A * obs::kElementSize;
  std::fill_n(observations_.begin() + e * obs_per_env, obs_per_env, 0.0f);
  std::fill_n(lengths_.begin() + e * A, A, 0);
  std::fill_n(rewards_.begin() + e * A, A, 0.0);
  std::fill_n(collided_.begin() + e * A, A, 0);
  std::fill_n(reached_.begin() + e * A, A, 0);
  std::fill_n(position_error_.begin() + e * A, A, 0.0);
  std::fill_n(orientation_error_.begin() + e * A, A, 0.0);
  std::fill_n(joint_positions_.begin() + e * A * kDof, A * kDof, 0.0);
  std::fill_n(goal_configurations_.begin() + e * A * kDof, A * kDof, 0.0);
  std::fill_n(ee_poses_.begin() + e * A * 7, A * 7, 0.0);
  std::fill_n(target_poses_.begin() + e * A * 7, A * 7, 0.0);
  std::fill_n(base_poses_.begin() + e * A * 7, A * 7, 0.0);
  for (int i = 0; i < d.num_arms; ++i) {
    for (int k = 0; k < 7; ++k) base_poses_[(e * A + i) * 7 + k] = d.task.base_poses[i][k];
  }
  write_outputs(e, true);
}

void BatchedEnv::write_outputs(int e, bool after_reset) {
  const EnvData& d = envs_[e];
  const size_t A = max_arms_;
  env_observe(model_, d, observations_.data() + e * A * A * obs::kElementSize, max_arms_, lengths_.data() + e * A);
  num_arms_[e] = d.num_arms;
  episode_steps_[e] = d.steps;
  terminated_[e] = after_reset ? 0 : d.last.terminated;
  truncated_[e] = after_reset ? 0 : d.last.truncated;
  success_[e] = after_reset ? 0 : d.last.success;
  for (int i = 0; i < d.num_arms; ++i) {
    const size_t s = e * A + i;
    rewards_[s] = after_reset ? 0.0 : d.reward[i];
    collided_[s] = d.collided[i];
    reached_[s] = d.reached[i];
    position_error_[s] = d.position_error[i];
    orientation_error_[s] = d.orientation_error[i];
    for (int k = 0; k < kDof; ++k) {
      joint_positions_[s * kDof + k] = d.q(i, k);
      goal_configurations_[s * kDof + k] = d.q_interp(i, k);
    }
    const Pose ee = transform_to_pose(d.ee[i]);
    const Pose target = transform_to_pose(d.target[i]);
    for (int k = 0; k < 7; ++k) {
      ee_poses_[s * 7 + k] = ee[k];
      target_poses_[s * 7 + k] = target[k];
    }
  }
}

void BatchedEnv::reset(std::uint64_t seed) {
  next_sequential_ = 0;
  for (int e = 0; e < options_.num_envs; ++e) {
    rngs_[e].seed(task_seed(seed, static_cast<std::uint64_t>(e)));
    task_keys_[e] = next_key(*tasks_, options_.sequential, next_sequential_, rngs_[e]);
  }
  pool_.parallel_for(options_.num_envs, [&](int begin, int end) {
    for (int e = begin; e < end; ++e) start_episode(e, nullptr);
  });
}

void BatchedEnv::reset_env(int e, std::optional<std::uint64_t> seed) {
  if (e < 0 || e >= options_.num_envs) throw std::out_of_range("batched env: no env " + std::to_string(e));
  if (seed) rngs_[e].seed(task_seed(*seed, static_cast<std::uint64_t>(e)));
  task_keys_[e] = next_key(*tasks_, options_.sequential, next_sequential_, rngs_[e]);
  start_episode(e, nullptr);
}

void BatchedEnv::reset_env_with_task(int e, const Task& task) {
  if (e < 0 || e >= options_.num_envs) throw std::out_of_range("batched env: no env " + std::to_string(e));
  start_episode(e, &task);
}

void BatchedEnv::step(const double* actions) {
  const int E = options_.num_envs;
  for (int e = 0; e < E; ++e) {
    if (envs_[e].num_arms == 0) throw std::logic_error("batched env: call reset before step");
    needs_reset_[e] = options_.autoreset && envs_[e].done;
    if (needs_reset_[e]) task_keys_[e] = next_key(*tasks_, options_.sequential, next_sequential_, rngs_[e]);
  }
  const size_t stride = static_cast<size_t>(max_arms_) * kDof;
  pool_.parallel_for(E, [&](int begin, int end) {
    for (int e = begin; e < end; ++e) {
      if (needs_reset_[e]) {
        start_episode(e, nullptr);
      } else {
        // A finished env without autoreset: env_step returns its final outcome again.
        const bool was_done = envs_[e].done;
        env_step(model_, envs_[e], actions + e * stride);
        write_outputs(e, false);
        needs_reset_[e] = was_done ? 0 : 2;  // 2: stepped while running (may have just finished)
      }
    }
  });
  // Bookkeeping of finished episodes in env order, so the curriculum is deterministic.
  bool graduated = false;
  for (int e = 0; e < E; ++e) {
    if (needs_reset_[e] != 2 || !envs_[e].done) continue;
    ++episodes_finished_;
    if (curriculum_) graduated = curriculum_->record(envs_[e].last.success) || graduated;
  }
  if (graduated) {
    for (auto& d : envs_) apply_tolerances(d);
  }
}

std::array<long long, 3> BatchedEnv::collision_queries() const {
  std::array<long long, 3> out{0, 0, 0};
  for (const EnvData& d : envs_) {
    out[0] += d.past_checks, out[1] += d.past_exact_queries, out[2] += d.past_gjk_queries;
    if (d.checker) out[0] += d.checker->checks(), out[1] += d.checker->exact_queries(), out[2] += d.checker->gjk_queries();
  }
  return out;
}

}  // namespace armada
