#include "armada/env/task_source.hpp"

#include <algorithm>
#include <random>
#include <stdexcept>
#include <string>

namespace armada {

TaskList::TaskList(std::vector<int> arm_counts, std::vector<double> speed, std::vector<double> difficulty,
                   std::vector<double> base_poses, std::vector<double> start, std::vector<double> goal,
                   std::vector<double> goal_end, std::vector<double> target_poses)
    : arm_counts_(std::move(arm_counts)),
      speed_(std::move(speed)),
      difficulty_(std::move(difficulty)),
      base_poses_(std::move(base_poses)),
      start_(std::move(start)),
      goal_(std::move(goal)),
      goal_end_(std::move(goal_end)),
      target_poses_(std::move(target_poses)) {
  index_rows();
}

TaskList::TaskList(const std::vector<Task>& tasks) {
  for (const Task& t : tasks) {
    const int n = static_cast<int>(t.base_poses.size());
    arm_counts_.push_back(n);
    speed_.push_back(t.speed);
    difficulty_.push_back(t.difficulty);
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < 7; ++k) {
        base_poses_.push_back(t.base_poses[i][k]);
        target_poses_.push_back(t.target_poses.at(i)[k]);
      }
      for (int k = 0; k < kDof; ++k) {
        start_.push_back(t.start(i, k));
        goal_.push_back(t.goal(i, k));
        goal_end_.push_back(t.goal_end.rows() == n ? t.goal_end(i, k) : t.goal(i, k));
      }
    }
  }
  index_rows();
}

void TaskList::index_rows() {
  const size_t count = arm_counts_.size();
  if (speed_.size() != count || difficulty_.size() != count) {
    throw std::invalid_argument("task list: expected speed and difficulty for each of the " + std::to_string(count) +
                                " tasks");
  }
  first_row_.resize(count + 1);
  long long rows = 0;
  for (size_t i = 0; i < count; ++i) {
    if (arm_counts_[i] < 1) throw std::invalid_argument("task list: task " + std::to_string(i) + " has no arms");
    first_row_[i] = rows;
    rows += arm_counts_[i];
    max_arms_ = std::max(max_arms_, arm_counts_[i]);
  }
  first_row_[count] = rows;
  auto check = [&](const std::vector<double>& v, int width, const char* name) {
    if (static_cast<long long>(v.size()) != rows * width) {
      throw std::invalid_argument(std::string("task list: expected ") + name + " of " + std::to_string(rows) +
                                  " x " + std::to_string(width) + " values, got " + std::to_string(v.size()));
    }
  };
  check(base_poses_, 7, "base_poses");
  check(target_poses_, 7, "target_poses");
  check(start_, kDof, "start");
  check(goal_, kDof, "goal");
  check(goal_end_, kDof, "goal_end");
}

void TaskList::get(std::uint64_t key, Task& task) const {
  if (key >= arm_counts_.size()) {
    throw std::out_of_range("task list: index " + std::to_string(key) + " out of range for " +
                            std::to_string(arm_counts_.size()) + " tasks");
  }
  const int n = arm_counts_[key];
  const long long r0 = first_row_[key];
  task.base_poses.resize(n);
  task.target_poses.resize(n);
  task.start.resize(n, kDof);
  task.goal.resize(n, kDof);
  task.goal_end.resize(n, kDof);
  for (int i = 0; i < n; ++i) {
    const long long r = r0 + i;
    for (int k = 0; k < 7; ++k) {
      task.base_poses[i][k] = base_poses_[r * 7 + k];
      task.target_poses[i][k] = target_poses_[r * 7 + k];
    }
    for (int k = 0; k < kDof; ++k) {
      task.start(i, k) = start_[r * kDof + k];
      task.goal(i, k) = goal_[r * kDof + k];
      task.goal_end(i, k) = goal_end_[r * kDof + k];
    }
  }
  task.speed = speed_[key];
  task.difficulty = difficulty_[key];
  task.valid = true;
}

TaskSamplerSource::TaskSamplerSource(int arms_min, int arms_max, bool dynamic, const TaskSamplerOptions& options,
                                     const ArmModel& model)
    : model_(&model), arms_min_(arms_min), arms_max_(arms_max), dynamic_(dynamic), options_(options) {
  if (arms_min < 1 || arms_max < arms_min) {
    throw std::invalid_argument("task sampler source: expected 1 <= arms_min <= arms_max, got " +
                                std::to_string(arms_min) + ", " + std::to_string(arms_max));
  }
}

void TaskSamplerSource::get(std::uint64_t key, Task& task) const {
  std::mt19937_64 rng(key);
  const int n = std::uniform_int_distribution<int>(arms_min_, arms_max_)(rng);
  task = sample_task(*model_, n, dynamic_, rng(), options_);
  if (!task.valid) throw std::runtime_error("task sampler source: no valid " + std::to_string(n) + "-arm task found");
}

}  // namespace armada
