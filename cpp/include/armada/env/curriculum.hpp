// The reach-tolerance curriculum of the paper (supplementary Table 4).
#pragma once

#include <vector>

#include "armada/env/env_config.hpp"

namespace armada {

/// Tracks the success of finished training episodes and tightens the reach tolerances one
/// level at a time: it graduates when the success rate over the latest `window` episodes at
/// the current level exceeds `graduation_success` (the window must be full first).
class Curriculum {
 public:
  /// A curriculum over config.levels, starting at level 0. Throws std::invalid_argument when
  /// there are no levels.
  explicit Curriculum(const CurriculumConfig& config);
  /// Records one finished episode; returns true when this episode made it graduate.
  bool record(bool success);
  /// The current level (0-based).
  int level() const { return level_; }
  /// Number of levels.
  int num_levels() const { return static_cast<int>(config_.levels.size()); }
  /// The tolerances of the current level.
  const CurriculumLevel& tolerances() const { return config_.levels[level_]; }
  /// Success rate over the episodes recorded at this level (at most `window`), 0 when none.
  double success_rate() const;
  /// Episodes recorded at this level so far, capped at the window.
  int episodes_in_window() const { return count_; }
  /// Jumps to a level (for resuming training) and clears the window. Throws
  /// std::invalid_argument when out of range.
  void set_level(int level);

 private:
  CurriculumConfig config_;
  std::vector<char> window_;
  int level_ = 0;
  int next_ = 0;
  int count_ = 0;
  int successes_ = 0;
};

}  // namespace armada
