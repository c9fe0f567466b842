#include "armada/planning/safety_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/observation.hpp"

namespace armada {

void SafetyFilterOptions::validate() const {
  if (!(std::isfinite(clearance) && clearance >= 0)) {
    throw std::invalid_argument("expected a safety filter clearance >= 0 m, got " + std::to_string(clearance));
  }
  if (!(std::isfinite(reach) && reach > 0 && reach <= 1)) {
    throw std::invalid_argument("expected a safety filter reach in (0, 1], got " + std::to_string(reach));
  }
  if (!(std::isfinite(lead) && lead >= 0)) {
    throw std::invalid_argument("expected a safety filter lead >= 0 steps, got " + std::to_string(lead));
  }
  if (!(std::isfinite(resolution) && resolution >= 0)) {
    throw std::invalid_argument("expected a safety filter resolution >= 0 rad, got " + std::to_string(resolution));
  }
  if (scales.empty()) throw std::invalid_argument("expected at least one safety filter scale");
  double previous = 2.0;
  for (double s : scales) {
    if (!(s > 0 && s <= 1 && s < previous)) {
      throw std::invalid_argument("expected safety filter scales in (0, 1], decreasing, got " + std::to_string(s));
    }
    previous = s;
  }
}

struct SafetyFilter::Checkers {
  std::unique_ptr<CollisionChecker> contact, clear;
};

// Keyed by the raw bytes of a sequence's base poses (exactly what the arm observes).
struct SafetyFilter::Cache {
  std::unordered_map<std::string, Checkers> teams;
};

SafetyFilter::SafetyFilter(const ArmModel& model, const SafetyFilterOptions& options)
    : model_(&model), options_(options), cache_(std::make_unique<Cache>()) {
  options_.validate();
  // An unknown or missing backend throws here, not at the first arm.
  make_collision_checker(Team(model, {Pose((Pose() << 0, 0, 0, 0, 0, 0, 1).finished())}), options_.backend);
}

SafetyFilter::~SafetyFilter() = default;
SafetyFilter::SafetyFilter(SafetyFilter&&) noexcept = default;
SafetyFilter& SafetyFilter::operator=(SafetyFilter&&) noexcept = default;

int SafetyFilter::cached_teams() const { return static_cast<int>(cache_->teams.size()); }

SafetyFilter::Checkers& SafetyFilter::checkers_for(const float* sequence, int length) {
  std::string key(static_cast<size_t>(length) * 7 * sizeof(float), '\0');
  for (int j = 0; j < length; ++j) {
    std::memcpy(&key[static_cast<size_t>(j) * 7 * sizeof(float)], sequence + static_cast<size_t>(j) * obs::kElementSize + obs::kBase,
                7 * sizeof(float));
  }
  auto it = cache_->teams.find(key);
  if (it != cache_->teams.end()) return it->second;
  std::vector<Pose> bases(length);
  for (int j = 0; j < length; ++j) {
    for (int k = 0; k < 7; ++k) bases[j][k] = sequence[static_cast<size_t>(j) * obs::kElementSize + obs::kBase + k];
  }
  const Team team(*model_, bases);  // throws for a bad pose; the checkers keep copies
  Checkers c;
  c.contact = make_collision_checker(team, options_.backend);
  if (options_.clearance > 0) c.clear = make_clearance_checker(team, options_.clearance, options_.backend);
  return cache_->teams.emplace(std::move(key), std::move(c)).first->second;
}

void SafetyFilter::filter(const float* observations, const std::int32_t* lengths, int count, int seq_capacity,
                          double* actions, double* applied) {
  // Emptied here only, never while a call holds its entries (up to `count` new teams).
  if (static_cast<int>(cache_->teams.size()) + count > cache_capacity()) cache_->teams.clear();
  // Every team first, so that a bad pose or joint throws before any action is changed.
  std::vector<Checkers*> teams(count, nullptr);
  for (int a = 0; a < count; ++a) {
    const float* seq = observations + static_cast<size_t>(a) * seq_capacity * obs::kElementSize;
    for (int j = 0; j < lengths[a]; ++j) {
      const float* el = seq + static_cast<size_t>(j) * obs::kElementSize;
      for (int k = 0; k < kDof; ++k) {
        if (!std::isfinite(el[obs::kJoints + k])) {
          throw std::invalid_argument("expected finite joint positions in the observation of arm " + std::to_string(a) +
                                      ", element " + std::to_string(j));
        }
      }
    }
    if (lengths[a] > 0) teams[a] = &checkers_for(seq, lengths[a]);
  }
  std::vector<char> colliding;
  for (int a = 0; a < count; ++a) {
    if (applied) applied[a] = 1.0;
    const int len = lengths[a];
    if (len <= 0) continue;
    const float* seq = observations + static_cast<size_t>(a) * seq_capacity * obs::kElementSize;
    Checkers& checkers = *teams[a];
    TeamConfiguration Q(len, kDof);
    for (int j = 0; j < len; ++j) {
      for (int k = 0; k < kDof; ++k) Q(j, k) = seq[static_cast<size_t>(j) * obs::kElementSize + obs::kJoints + k];
    }
    // The observing arm is the last element; its neighbours stay where they are now, or (with a
    // lead) also go on as their last step went.
    const int self = len - 1;
    const bool predicts = options_.lead > 0 && len > 1;
    TeamConfiguration ahead;
    if (predicts) {
      ahead = Q;
      for (int j = 0; j < self; ++j) {
        for (int k = 0; k < kDof; ++k) {
          const float prev = seq[static_cast<size_t>(j) * obs::kElementSize + obs::kJointsPrev + k];
          ahead(j, k) += options_.lead * (Q(j, k) - static_cast<double>(prev));
        }
      }
    }
    double* act = actions + static_cast<size_t>(a) * kDof;
    const JointVector q = Q.row(self).transpose();
    // The end of the checked segment first, then (with a resolution) its interior; never the
    // start, the arm's joints now.
    const auto passes_at = [&](CollisionChecker& checker, TeamConfiguration& team, double s) {
      const double length = s * options_.reach;
      int steps = 1;
      if (options_.resolution > 0) {
        double widest = 0;
        for (int k = 0; k < kDof; ++k) widest = std::max(widest, std::abs(length * act[k]));
        steps = std::max(1, static_cast<int>(std::ceil(widest / options_.resolution)));
      }
      const auto clear_at = [&](int i) {
        const double f = length * i / steps;
        for (int k = 0; k < kDof; ++k) team(self, k) = q[k] + f * act[k];
        checker.colliding_arms(team, colliding);
        return !colliding[self];
      };
      if (!clear_at(steps)) return false;
      for (int i = 1; i < steps; ++i) {
        if (!clear_at(i)) return false;
      }
      return true;
    };
    const auto passes = [&](CollisionChecker& checker, double s, bool ahead_too) {
      return passes_at(checker, Q, s) && (!ahead_too || passes_at(checker, ahead, s));
    };
    double chosen = 0.0;
    for (const bool ahead_too : {true, false}) {
      if (ahead_too && !predicts) continue;
      for (CollisionChecker* checker : {checkers.clear.get(), checkers.contact.get()}) {
        if (!checker) continue;
        for (double s : options_.scales) {
          if (passes(*checker, s, ahead_too)) {
            chosen = s;
            break;
          }
        }
        if (chosen > 0) break;
      }
      if (chosen > 0) break;
    }
    for (int k = 0; k < kDof; ++k) act[k] *= chosen;
    if (applied) applied[a] = chosen;
  }
}

}  // namespace armada
