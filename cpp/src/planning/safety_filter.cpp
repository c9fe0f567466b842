#include "armada/planning/safety_filter.hpp"

#include <algorithm>
#include <cmath>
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
  if (!(std::isfinite(yield_step) && yield_step >= 0)) {
    throw std::invalid_argument("expected a safety filter yield_step >= 0 rad, got " + std::to_string(yield_step));
  }
  if (!(std::isfinite(yield_distance) && yield_distance > 0)) {
    throw std::invalid_argument("expected a safety filter yield_distance > 0 m, got " + std::to_string(yield_distance));
  }
  if (!(std::isfinite(yield_tolerance) && yield_tolerance > 0)) {
    throw std::invalid_argument("expected a safety filter yield_tolerance > 0 m, got " +
                                std::to_string(yield_tolerance));
  }
  if (!(std::isfinite(slide) && slide >= 0)) {
    throw std::invalid_argument("expected a safety filter slide >= 0, got " + std::to_string(slide));
  }
  if (!(std::isfinite(yield_progress) && yield_progress >= 0)) {
    throw std::invalid_argument("expected a safety filter yield_progress >= 0 m, got " + std::to_string(yield_progress));
  }
  if (!(yield_stopped > 0)) {  // infinity allowed: every neighbour counts as stopped
    throw std::invalid_argument("expected a safety filter yield_stopped > 0 rad, got " + std::to_string(yield_stopped));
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

bool SafetyFilterOptions::operator==(const SafetyFilterOptions& other) const {
  bool same = true;
  visit_fields([&](const char*, auto member, const char*) { same = same && this->*member == other.*member; });
  return same;
}

// A team's checkers: its contact checker, and with a clearance the checker of its grown model
// between arms only (the clearance test's verdict is contact's or'ed with grown's, as
// make_clearance_checker's, so that contact's verdicts serve both tests).
struct SafetyFilter::Checkers {
  std::unique_ptr<CollisionChecker> contact, grown;
  std::shared_ptr<const ArmModel> grown_model;  // outlives `grown`, whose team refers to it
  std::unique_ptr<Team> grown_team;
};

// Keyed by the raw bytes of a sequence's base poses (exactly what the arm observes).
struct SafetyFilter::Cache {
  std::unordered_map<std::string, Checkers> teams;
  std::unordered_map<std::string, std::unique_ptr<CollisionChecker>> pairs;  // yielding's two-arm teams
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

namespace {

const float* element(const float* sequence, int j) { return sequence + static_cast<size_t>(j) * obs::kElementSize; }

Pose base_of(const float* sequence, int j) {
  Pose p;
  for (int k = 0; k < 7; ++k) p[k] = element(sequence, j)[obs::kBase + k];
  return p;
}

// Appends element j's base pose, as raw bytes, to a cache key.
void append_base(std::string& key, const float* sequence, int j) {
  key.append(reinterpret_cast<const char*>(element(sequence, j) + obs::kBase), 7 * sizeof(float));
}

// Samples on the way of `action` scaled by `length` that a check at `resolution` (rad) takes:
// consecutive ones at most that far apart in every joint; 1 (the end only) with resolution 0.
int way_steps(double length, const double* action, double resolution) {
  if (!(resolution > 0)) return 1;
  double widest = 0;
  for (int k = 0; k < kDof; ++k) widest = std::max(widest, std::abs(length * action[k]));
  return std::max(1, static_cast<int>(std::ceil(widest / resolution)));
}

bool stopped(const float* el, double threshold) {
  for (int k = 0; k < kDof; ++k) {
    if (std::abs(static_cast<double>(el[obs::kJoints + k]) - el[obs::kJointsPrev + k]) > threshold) {
      return false;
    }
  }
  return true;
}

}  // namespace

// The checker of arm `self`'s team with arm `neighbour` (two arms), or of `self` alone with
// neighbour < 0, in the sequence's frame.
CollisionChecker& SafetyFilter::pair_checker(const float* sequence, int neighbour, int self) {
  std::string key;
  append_base(key, sequence, self);
  if (neighbour >= 0) append_base(key, sequence, neighbour);
  auto it = cache_->pairs.find(key);
  if (it != cache_->pairs.end()) return *it->second;
  std::vector<Pose> bases{base_of(sequence, self)};
  if (neighbour >= 0) bases.push_back(base_of(sequence, neighbour));
  const Team team(*model_, bases);
  return *cache_->pairs.emplace(std::move(key), make_collision_checker(team, options_.backend)).first->second;
}

// The two-arm checker of the arm whose sequence this is (its element last) with its nearest
// neighbour within yield_distance (with stuck_only, of the neighbours it yields to: stopped, short
// of their targets and farther from them than the arm), their configuration (the arm first) in
// `pair` and their separation in `distance`; null where there is none.
CollisionChecker* SafetyFilter::nearest_neighbour(const float* sequence, int length, const TeamConfiguration& Q,
                                                  bool stuck_only, TeamConfiguration& pair, double& distance) {
  const int self = length - 1;
  const double own_error = obs::target_error(element(sequence, self));
  TeamConfiguration candidate(2, kDof);
  CollisionChecker* nearest = nullptr;
  distance = options_.yield_distance;
  for (int j = 0; j < self; ++j) {
    if (stuck_only) {
      const float* el = element(sequence, j);
      const double error = obs::target_error(el);
      if (error < options_.yield_tolerance || !(own_error < error)) continue;
      const bool stuck = stopped(el, options_.yield_stopped) ||
                         (options_.yield_progress > 0 && obs::target_error(el, true) - error < options_.yield_progress);
      if (!stuck) continue;
    }
    CollisionChecker& checker = pair_checker(sequence, j, self);
    candidate.row(0) = Q.row(self);
    candidate.row(1) = Q.row(j);
    // The two arms' separation alone: neither arm's self pairs nor the ground; only one below
    // the nearest so far matters, so a farther pair costs no exact test.
    const double d = checker.arm_distance_within(candidate, distance);
    if (d > distance) continue;
    distance = d;
    pair = candidate;
    nearest = &checker;
  }
  return nearest;
}

namespace {

// Forward differences, in the first arm's joints, of a separation `d` at `config`: two arms'
// from each other (arms true: arm_distance), or one arm's from itself and the ground
// (min_distance of a one-arm checker); false where it is flat (or not finite).
bool separation_gradient(CollisionChecker& checker, const TeamConfiguration& config, double d, bool arms,
                         JointVector& gradient) {
  constexpr double kDelta = 0.02;
  // Turning one joint by kDelta moves no point of the arm farther than 2 reach kDelta (every
  // point and every joint axis lie within reach of the base), so the separation there is at
  // most that much above d: capped there (with room for rounding), the query is exact.
  const double cap = d + 2.0 * checker.team().model().reach() * kDelta * (1 + 1e-6) + 1e-9;
  for (int k = 0; k < kDof; ++k) {
    TeamConfiguration moved = config;
    moved(0, k) += kDelta;
    gradient[k] = ((arms ? checker.arm_distance_within(moved, cap) : checker.min_distance(moved)) - d) / kDelta;
  }
  const double widest = gradient.cwiseAbs().maxCoeff();
  return widest > 1e-9 && std::isfinite(widest);
}

}  // namespace

// The yielding action of the arm whose sequence this is (its element last), written to `action`;
// false (nothing written) where it has no stuck neighbour to make way for.
bool SafetyFilter::yielding_action(const float* sequence, int length, const TeamConfiguration& Q, double* action) {
  TeamConfiguration pair(2, kDof);
  double d = 0;
  CollisionChecker* nearest = nearest_neighbour(sequence, length, Q, true, pair, d);
  JointVector gradient;
  if (!nearest || !separation_gradient(*nearest, pair, d, true, gradient)) return false;
  const double widest = gradient.cwiseAbs().maxCoeff();
  for (int k = 0; k < kDof; ++k) action[k] = options_.yield_step * gradient[k] / widest;
  return true;
}

// The samples of the way from q along `action` scaled by `length`, `steps` of them (its end
// and, with more than one, its interior; never q itself), in way_, and their verdicts (the
// moving arm, the team's last, against `team`'s others, itself and the ground) in one batched
// query; returns the verdicts, valid until the next call.
const bool* SafetyFilter::way_hits(CollisionChecker& checker, const TeamConfiguration& team, const JointVector& q,
                                   const double* action, double length, int steps) {
  way_.resize(static_cast<size_t>(steps) * kDof);
  if (static_cast<size_t>(steps) > way_hits_capacity_) {
    way_hits_ = std::make_unique<bool[]>(way_hits_capacity_ = static_cast<size_t>(steps));
  }
  for (int i = 1; i <= steps; ++i) {
    const double f = length * i / steps;
    for (int k = 0; k < kDof; ++k) way_[static_cast<size_t>(i - 1) * kDof + k] = q[k] + f * action[k];
  }
  checker.moving_arm_collisions(team, way_.data(), static_cast<size_t>(steps), way_hits_.get());
  return way_hits_.get();
}

// The sliding version of `action` (see SafetyFilterOptions::slide), in place, whose smallest
// factor `scale` was stopped; false (nothing written) where the arm does not move, or where its
// action is clear of itself and the ground and it has no neighbour within yield_distance.
bool SafetyFilter::sliding_action(const float* sequence, int length, const TeamConfiguration& Q, double scale,
                                  double* action) {
  Eigen::Map<JointVector> a(action);
  const double widest = a.cwiseAbs().maxCoeff();
  if (!(widest > 0)) return false;
  const int self = length - 1;
  // The arm alone first: where its own way (at the smallest factor) meets itself or the ground,
  // it slides off the first such sample; otherwise off its nearest neighbour.
  CollisionChecker& alone = pair_checker(sequence, -1, self);
  const double length_checked = scale * options_.reach;
  const int steps = way_steps(length_checked, action, options_.resolution);
  TeamConfiguration one = Q.row(self);
  const bool* hits = way_hits(alone, one, Q.row(self).transpose(), action, length_checked, steps);
  const bool* first = std::find(hits, hits + steps, true);
  JointVector g;
  if (first != hits + steps) {
    one = Eigen::Map<const TeamConfiguration>(way_.data() + (first - hits) * kDof, 1, kDof);
    if (!separation_gradient(alone, one, alone.min_distance(one), false, g)) return false;
  } else {
    if (length < 2) return false;
    TeamConfiguration pair(2, kDof);
    double d = 0;
    CollisionChecker* nearest = nearest_neighbour(sequence, length, Q, false, pair, d);
    if (!nearest || !separation_gradient(*nearest, pair, d, true, g)) return false;
  }
  const double toward = a.dot(g);
  if (toward < 0) a -= (toward / g.squaredNorm()) * g;
  a += (options_.slide * widest / g.norm()) * g;
  return true;
}

SafetyFilter::Checkers& SafetyFilter::checkers_for(const float* sequence, int length) {
  std::string key;
  key.reserve(static_cast<size_t>(length) * 7 * sizeof(float));
  for (int j = 0; j < length; ++j) append_base(key, sequence, j);
  auto it = cache_->teams.find(key);
  if (it != cache_->teams.end()) return it->second;
  std::vector<Pose> bases(length);
  for (int j = 0; j < length; ++j) bases[j] = base_of(sequence, j);
  const Team team(*model_, bases);  // throws for a bad pose; the checkers keep copies
  Checkers c;
  c.contact = make_collision_checker(team, options_.backend);
  if (options_.clearance > 0) {
    if (!grown_model_) grown_model_ = clearance_model(*model_, options_.clearance);
    c.grown_model = grown_model_;
    c.grown_team = std::make_unique<Team>(*c.grown_model, bases);
    c.grown = make_collision_checker(*c.grown_team, "native");
  }
  return cache_->teams.emplace(std::move(key), std::move(c)).first->second;
}

void SafetyFilter::filter(const float* observations, const std::int32_t* lengths, int count, int seq_capacity,
                          double* actions, double* applied) {
  // Emptied here only, never while a call holds its entries (up to `count` new teams).
  if (static_cast<int>(cache_->teams.size()) + count > cache_capacity()) cache_->teams.clear();
  // Pair checkers are held only while one arm's yielding_action runs, so any size may be emptied here.
  if (static_cast<int>(cache_->pairs.size()) > 4 * cache_capacity()) cache_->pairs.clear();
  // Every team first, so that a bad pose or joint throws before any action is changed.
  std::vector<Checkers*> teams(count, nullptr);
  for (int a = 0; a < count; ++a) {
    const float* seq = observations + static_cast<size_t>(a) * seq_capacity * obs::kElementSize;
    for (int j = 0; j < lengths[a]; ++j) {
      const float* el = element(seq, j);
      for (int k = 0; k < kDof; ++k) {
        if (!std::isfinite(el[obs::kJoints + k])) {
          throw std::invalid_argument("expected finite joint positions in the observation of arm " + std::to_string(a) +
                                      ", element " + std::to_string(j));
        }
      }
    }
    if (lengths[a] > 0) teams[a] = &checkers_for(seq, lengths[a]);
  }
  // The grown model is the exact polytopes grown by half the clearance: two arms that touch in
  // the exact geometry overlap there too, so where contact's geometry between arms is the exact
  // one (native, exact), a way the grown team finds free between arms is free between arms in
  // contact's geometry, and only the arm's own self and ground contacts remain to check.
  const bool grown_implies_contact = options_.backend == "native" || options_.backend == "exact";
  for (int a = 0; a < count; ++a) {
    if (applied) applied[a] = 1.0;
    const int len = lengths[a];
    if (len <= 0) continue;
    const float* seq = observations + static_cast<size_t>(a) * seq_capacity * obs::kElementSize;
    Checkers& checkers = *teams[a];
    TeamConfiguration Q(len, kDof);
    for (int j = 0; j < len; ++j) {
      for (int k = 0; k < kDof; ++k) Q(j, k) = element(seq, j)[obs::kJoints + k];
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
          ahead(j, k) += options_.lead * (Q(j, k) - static_cast<double>(element(seq, j)[obs::kJointsPrev + k]));
        }
      }
    }
    double* act = actions + static_cast<size_t>(a) * kDof;
    const bool yielded = options_.yield_step > 0 && len > 1 && yielding_action(seq, len, Q, act);
    if (yielded) ++yields_;
    const JointVector q = Q.row(self).transpose();
    // The checked segment's samples, its end and (with a resolution) its interior, never its
    // start (the arm's joints now), in one batched query of the moving arm against the others.
    const auto passes_at = [&](CollisionChecker& checker, const TeamConfiguration& team, double s) {
      const double length = s * options_.reach;
      const int steps = way_steps(length, act, options_.resolution);
      const bool* hits = way_hits(checker, team, q, act, length, steps);
      return std::none_of(hits, hits + steps, [](bool hit) { return hit; });
    };
    // Each way's verdict (neighbours now or ahead, factor) for contact and for the grown model,
    // and the arm's own (alone: self and ground), computed once per action: -1 not yet, 0
    // blocked, 1 free.
    const size_t factors = options_.scales.size();
    std::vector<signed char> memo(5 * factors, -1);
    CollisionChecker* alone = nullptr;  // the arm by itself (pair_checker's), fetched at first use
    TeamConfiguration own;
    const auto way_free = [&](bool grown, bool ahead_of, size_t i) {
      signed char& v = memo[(grown * 2 + ahead_of) * factors + i];
      if (v < 0) v = passes_at(grown ? *checkers.grown : *checkers.contact, ahead_of ? ahead : Q, options_.scales[i]);
      return v == 1;
    };
    const auto own_way_free = [&](size_t i) {
      signed char& v = memo[4 * factors + i];
      if (v < 0) {
        if (!alone) {
          alone = &pair_checker(seq, -1, self);
          own = Q.row(self);
        }
        v = passes_at(*alone, own, options_.scales[i]);
      }
      return v == 1;
    };
    // The clearance test: contact's way and the grown model's both free (where the grown model
    // implies contact between arms: the grown way and the arm's own, the same verdict with one
    // query between arms; the grown one first, as the one that blocks where arms are close).
    const auto way_passes = [&](bool clearance, bool ahead_of, size_t i) {
      if (clearance && grown_implies_contact) return way_free(true, ahead_of, i) && own_way_free(i);
      return way_free(false, ahead_of, i) && (!clearance || way_free(true, ahead_of, i));
    };
    // The first factor that passes: the clearance test, then contact alone; with ahead_too,
    // against the neighbours both where they are and where they are headed.
    const auto first_passing = [&](bool ahead_too) {
      for (bool clearance : {true, false}) {
        if (clearance && !checkers.grown) continue;
        for (size_t i = 0; i < factors; ++i) {
          if (way_passes(clearance, false, i) && (!ahead_too || way_passes(clearance, true, i))) {
            return options_.scales[i];
          }
        }
      }
      return 0.0;
    };
    const auto passing = [&] {
      const double s = predicts ? first_passing(true) : 0.0;
      return s > 0 ? s : first_passing(false);
    };
    double chosen = passing();
    // A slid action that fails too is scaled by 0 below, as the original would have been.
    if (chosen == 0.0 && options_.slide > 0 && !yielded && sliding_action(seq, len, Q, options_.scales.back(), act)) {
      std::fill(memo.begin(), memo.end(), -1);  // a new action
      chosen = passing();
      if (chosen > 0) ++slides_;
    }
    for (int k = 0; k < kDof; ++k) act[k] *= chosen;
    if (applied) applied[a] = chosen;
  }
}

}  // namespace armada
