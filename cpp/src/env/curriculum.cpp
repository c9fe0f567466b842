#include "armada/env/curriculum.hpp"

#include <stdexcept>
#include <string>

namespace armada {

Curriculum::Curriculum(const CurriculumConfig& config) : config_(config) {
  if (config_.levels.empty()) throw std::invalid_argument("curriculum: expected at least one level");
  if (config_.window < 1) throw std::invalid_argument("curriculum: expected window >= 1");
  window_.assign(config_.window, 0);
}

bool Curriculum::record(bool success) {
  // A ring buffer of the latest `window` outcomes at this level.
  if (count_ == config_.window) successes_ -= window_[next_];
  else ++count_;
  window_[next_] = success ? 1 : 0;
  successes_ += window_[next_];
  next_ = (next_ + 1) % config_.window;
  if (count_ == config_.window && success_rate() > config_.graduation_success && level_ + 1 < num_levels()) {
    set_level(level_ + 1);
    return true;
  }
  return false;
}

double Curriculum::success_rate() const { return count_ ? static_cast<double>(successes_) / count_ : 0.0; }

void Curriculum::set_level(int level) {
  if (level < 0 || level >= num_levels()) {
    throw std::invalid_argument("curriculum: expected a level in [0, " + std::to_string(num_levels()) + "), got " +
                                std::to_string(level));
  }
  level_ = level;
  next_ = count_ = successes_ = 0;
  window_.assign(config_.window, 0);
}

}  // namespace armada
