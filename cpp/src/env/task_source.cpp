#include "armada/env/task_source.hpp"

#include <algorithm>
#include <random>
#include <stdexcept>
#include <string>

namespace armada {

// The arrays of a TaskList that owns them.
struct TaskList::Owned {
  std::vector<double> speed, difficulty, base_poses, start, goal, goal_end, target_poses;
};

TaskList TaskList::owning(std::vector<int> arm_counts, std::shared_ptr<Owned> a) {
  auto span = [](const std::vector<double>& v) { return Span{v.data(), v.size()}; };
  TaskList list(std::move(arm_counts), span(a->speed), span(a->difficulty), span(a->base_poses), span(a->start),
                span(a->goal), span(a->goal_end), span(a->target_poses), a);
  list.owns_arrays_ = true;
  return list;
}

TaskList::TaskList(std::vector<int> arm_counts, std::vector<double> speed, std::vector<double> difficulty,
                   std::vector<double> base_poses, std::vector<double> start, std::vector<double> goal,
                   std::vector<double> goal_end, std::vector<double> target_poses)
    : TaskList(owning(std::move(arm_counts),
                      std::make_shared<Owned>(Owned{std::move(speed), std::move(difficulty), std::move(base_poses),
                                                    std::move(start), std::move(goal), std::move(goal_end),
                                                    std::move(target_poses)}))) {}

TaskList::TaskList(std::vector<int> arm_counts, Span speed, Span difficulty, Span base_poses, Span start, Span goal,
                   Span goal_end, Span target_poses, std::shared_ptr<const void> owner)
    : arm_counts_(std::move(arm_counts)),
      speed_(speed),
      difficulty_(difficulty),
      base_poses_(base_poses),
      start_(start),
      goal_(goal),
      goal_end_(goal_end),
      target_poses_(target_poses),
      owner_(std::move(owner)) {
  index_rows();
}

namespace {
TaskList flattened(const std::vector<Task>& tasks) {
  std::vector<int> arm_counts;
  std::vector<double> speed, difficulty, base_poses, start, goal, goal_end, target_poses;
  for (const Task& t : tasks) {
    const int n = static_cast<int>(t.base_poses.size());
    arm_counts.push_back(n);
    speed.push_back(t.speed);
    difficulty.push_back(t.difficulty);
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < 7; ++k) {
        base_poses.push_back(t.base_poses[i][k]);
        target_poses.push_back(t.target_poses.at(i)[k]);
      }
      for (int k = 0; k < kDof; ++k) {
        start.push_back(t.start(i, k));
        goal.push_back(t.goal(i, k));
        goal_end.push_back(t.goal_end.rows() == n ? t.goal_end(i, k) : t.goal(i, k));
      }
    }
  }
  return TaskList(std::move(arm_counts), std::move(speed), std::move(difficulty), std::move(base_poses),
                  std::move(start), std::move(goal), std::move(goal_end), std::move(target_poses));
}
}  // namespace

TaskList::TaskList(const std::vector<Task>& tasks) : TaskList(flattened(tasks)) {}

std::size_t TaskList::owned_bytes() const {
  std::size_t bytes = arm_counts_.size() * sizeof(int) + first_row_.size() * sizeof(long long);
  if (owns_arrays_) {
    for (const Span* v : {&speed_, &difficulty_, &base_poses_, &start_, &goal_, &goal_end_, &target_poses_}) {
      bytes += v->size * sizeof(double);
    }
  }
  return bytes;
}

void TaskList::index_rows() {
  const size_t count = arm_counts_.size();
  if (speed_.size != count || difficulty_.size != count) {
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
  auto check = [&](const Span& v, int width, const char* name) {
    if (static_cast<long long>(v.size) != rows * width || (v.size > 0 && v.data == nullptr)) {
      throw std::invalid_argument(std::string("task list: expected ") + name + " of " + std::to_string(rows) +
                                  " x " + std::to_string(width) + " values, got " + std::to_string(v.size));
    }
  };
  if (count > 0 && (speed_.data == nullptr || difficulty_.data == nullptr)) {
    throw std::invalid_argument("task list: expected speed and difficulty arrays");
  }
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
      task.base_poses[i][k] = base_poses_.data[r * 7 + k];
      task.target_poses[i][k] = target_poses_.data[r * 7 + k];
    }
    for (int k = 0; k < kDof; ++k) {
      task.start(i, k) = start_.data[r * kDof + k];
      task.goal(i, k) = goal_.data[r * kDof + k];
      task.goal_end(i, k) = goal_end_.data[r * kDof + k];
    }
  }
  task.speed = speed_.data[key];
  task.difficulty = difficulty_.data[key];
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
