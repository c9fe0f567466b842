// Where the batched env's episodes come from: a fixed list of tasks or the online sampler.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "armada/task/task_sampler.hpp"

namespace armada {

/// A source of episodes. get() must be safe to call from several threads at once.
class TaskSource {
 public:
  virtual ~TaskSource() = default;
  /// Number of distinct tasks, or -1 for an unbounded source (the sampler).
  virtual long long size() const = 0;
  /// The largest arm count this source produces.
  virtual int max_arms() const = 0;
  /// Writes the task for `key`: an index in [0, size()) for a list, any 64-bit value (a seed)
  /// for an unbounded source. Throws std::out_of_range for an index outside the list.
  virtual void get(std::uint64_t key, Task& task) const = 0;
};

/// A fixed list of tasks kept as flat arrays (rows of all arms of all tasks, as in
/// armada.TaskSet), so a million tasks cost no per-task allocation.
class TaskList : public TaskSource {
 public:
  /// A borrowed array of doubles (see the view constructor).
  struct Span {
    const double* data = nullptr;
    std::size_t size = 0;
  };
  /// Tasks from flat arrays: arm_counts (T); speed, difficulty (T); base_poses and
  /// target_poses (R x 7); start, goal, goal_end (R x 6) row-major, R = sum of arm_counts.
  /// Throws std::invalid_argument when the sizes disagree or a task has no arms.
  TaskList(std::vector<int> arm_counts, std::vector<double> speed, std::vector<double> difficulty,
           std::vector<double> base_poses, std::vector<double> start, std::vector<double> goal,
           std::vector<double> goal_end, std::vector<double> target_poses);
  /// A view of flat arrays laid out as above, not a copy (only the arm counts are copied):
  /// `owner` keeps them alive for as long as the list (and every copy of its shared pointer)
  /// lives, and they must not change meanwhile. Throws std::invalid_argument as above.
  TaskList(std::vector<int> arm_counts, Span speed, Span difficulty, Span base_poses, Span start, Span goal,
           Span goal_end, Span target_poses, std::shared_ptr<const void> owner);
  /// A list of tasks (copied).
  explicit TaskList(const std::vector<Task>& tasks);
  long long size() const override { return static_cast<long long>(arm_counts_.size()); }
  int max_arms() const override { return max_arms_; }
  void get(std::uint64_t key, Task& task) const override;
  /// Arm count of task i.
  int arm_count(long long i) const { return arm_counts_.at(i); }
  /// Bytes of task data this list holds itself (arm counts and row index; the arrays too
  /// unless it views them).
  std::size_t owned_bytes() const;

 private:
  struct Owned;
  static TaskList owning(std::vector<int> arm_counts, std::shared_ptr<Owned> arrays);
  void index_rows();
  std::vector<int> arm_counts_;
  std::vector<long long> first_row_;
  Span speed_, difficulty_, base_poses_, start_, goal_, goal_end_, target_poses_;
  std::shared_ptr<const void> owner_;
  bool owns_arrays_ = false;
  int max_arms_ = 0;
};

/// Tasks sampled online by the paper's sampler: the key seeds the arm count (uniform in
/// [arms_min, arms_max]) and the task, so a key always gives the same task.
class TaskSamplerSource : public TaskSource {
 public:
  /// Throws std::invalid_argument unless 1 <= arms_min <= arms_max.
  TaskSamplerSource(int arms_min, int arms_max, bool dynamic, const TaskSamplerOptions& options = {},
                    const ArmModel& model = ArmModel::ur5());
  long long size() const override { return -1; }
  int max_arms() const override { return arms_max_; }
  void get(std::uint64_t key, Task& task) const override;

 private:
  const ArmModel* model_;
  int arms_min_, arms_max_;
  bool dynamic_;
  TaskSamplerOptions options_;
};

}  // namespace armada
