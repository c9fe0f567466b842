#include "armada/planning/safety_filter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/multi_arm_env.hpp"
#include "armada/env/observation.hpp"
#include "collision/backends.hpp"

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
  if (substeps < 0) {
    throw std::invalid_argument("expected safety filter substeps >= 0, got " + std::to_string(substeps));
  }
  if (!(std::isfinite(kp) && kp > 0 && kp <= 1)) {
    throw std::invalid_argument("expected a safety filter kp in (0, 1], got " + std::to_string(kp));
  }
  if (!(std::isfinite(substep_dt) && substep_dt > 0)) {
    throw std::invalid_argument("expected a safety filter substep_dt > 0 s, got " + std::to_string(substep_dt));
  }
  if (!(std::isfinite(motion_margin) && motion_margin >= 0)) {
    throw std::invalid_argument("expected a safety filter motion_margin >= 0, got " + std::to_string(motion_margin));
  }
  if (!(std::isfinite(substep_spacing) && substep_spacing >= 0)) {
    throw std::invalid_argument("expected a safety filter substep_spacing >= 0 rad, got " +
                                std::to_string(substep_spacing));
  }
  if (!(std::isfinite(action_limit) && action_limit > 0)) {
    throw std::invalid_argument("expected a safety filter action_limit > 0 rad, got " + std::to_string(action_limit));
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
// make_clearance_checker's, so that contact's verdicts serve both tests). With the native
// backend, `grown` also tests each arm against itself and the ground in contact's geometry
// (make_native_clearance_checker): the clearance verdict in one query.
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
  if (options_.substeps > 0) {
    EnvConfig control;
    control.substeps = options_.substeps;
    control.kp = options_.kp;
    control.substep_dt = options_.substep_dt;
    control_ = std::make_unique<EnvModel>(control, model);
  }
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

// The samples of the way from q along `action` scaled by `scale`, in way_; returns how many.
// First (with substeps) the configurations the arm passes through in the env's step toward
// q + scale action, those substep_spacing apart and the last (way_substeps_ of them); then the
// straight way to q + scale reach action at the resolution (its end and, with more than one, its
// interior; never q itself). The filter asks for one way several times over (contact, the grown
// model, the arm alone, neighbours now and ahead, keeps_apart): the samples of the last way
// asked for are kept and not computed again.
int SafetyFilter::way_samples(const JointVector& q, const double* action, double scale) {
  const Eigen::Map<const JointVector> a(action);
  if (scale == way_scale_ && q == way_q_ && a == way_action_) return way_total_;
  const double length = scale * options_.reach;
  const int steps = way_steps(length, action, options_.resolution);
  const int substeps = options_.substeps;  // control_ exists where substeps > 0
  way_.resize(static_cast<size_t>(substeps + steps) * kDof);
  int kept = 0;
  if (substeps > 0) {
    TeamConfiguration now = q.transpose(), target(1, kDof);
    const double limit = options_.action_limit, spacing = options_.substep_spacing;
    for (int k = 0; k < kDof; ++k) target(0, k) = q[k] + std::clamp(scale * action[k], -limit, limit);
    JointVector last = q;  // the last configuration kept (the arm's joints now at first)
    for (int i = 0; i < substeps; ++i) {
      joint_substep(*control_, now, target);
      const JointVector qi = now.row(0).transpose();
      if (i + 1 < substeps && spacing > 0 && (qi - last).cwiseAbs().maxCoeff() < spacing) continue;
      for (int k = 0; k < kDof; ++k) way_[static_cast<size_t>(kept) * kDof + k] = qi[k];
      last = qi;
      ++kept;
    }
  }
  for (int i = 1; i <= steps; ++i) {
    const double f = length * i / steps;
    for (int k = 0; k < kDof; ++k) way_[static_cast<size_t>(kept + i - 1) * kDof + k] = q[k] + f * action[k];
  }
  way_q_ = q;
  way_action_ = a;
  way_scale_ = scale;
  way_substeps_ = kept;
  way_total_ = kept + steps;
  return way_total_;
}

// The farthest any point of the arm's capsules (which hold its polytopes) moves from q to each
// of the first `substeps` samples in way_ (the step's: way_substeps_ of them), in motion_: for a
// capsule of radius r on segment ab of a frame that moves by (R, t) -> (R', t'), at most the
// larger of its ends' displacements plus r |R' - R| (the spectral norm, sqrt(3 - trace(R' R^T))).
void SafetyFilter::step_motion(const JointVector& q, int substeps) {
  const ArmModel& model = *model_;
  const int frames = model.collision_frame_count();
  if (!start_frames_) {
    start_frames_ = std::make_unique<ArmData>(model);
    moved_frames_ = std::make_unique<ArmData>(model);
  }
  forward_kinematics(model, Transform{}, q, *start_frames_, frames);
  motion_.assign(static_cast<size_t>(substeps), 0.0);
  for (int t = 0; t < substeps; ++t) {
    const JointVector qt = Eigen::Map<const JointVector>(way_.data() + static_cast<size_t>(t) * kDof);
    forward_kinematics(model, Transform{}, qt, *moved_frames_, frames);
    double farthest = 0;
    for (const CapsuleSpec& c : model.capsules()) {
      const Transform& from = start_frames_->frames[c.frame];
      const Transform& to = moved_frames_->frames[c.frame];
      const double ends = std::max((to.apply(c.a) - from.apply(c.a)).norm(), (to.apply(c.b) - from.apply(c.b)).norm());
      const double turn = std::sqrt(std::max(0.0, 3.0 - (to.R * from.R.transpose()).trace()));
      farthest = std::max(farthest, ends + c.radius * turn);
    }
    motion_[static_cast<size_t>(t)] = farthest;
  }
}

// The way's samples (way_samples) and their verdicts (the moving arm, the team's last, against
// `team`'s others, itself and the ground) in one batched query, in way_hits_ (valid until the
// next call); returns how many. The substeps kept and the segment are the query's two ranges:
// each range's verdicts are exact up to its first hit, which is all that verdicts and
// sliding_action read.
int SafetyFilter::way_hits(CollisionChecker& checker, const TeamConfiguration& team, const JointVector& q,
                           const double* action, double scale) {
  const int total = way_samples(q, action, scale);
  checker.moving_arm_collisions(team, way_.data(), static_cast<size_t>(total), hits_buffer(static_cast<size_t>(total)),
                                static_cast<size_t>(way_substeps_));
  return total;
}

// way_hits against the neighbours both `now` and `ahead` in one query: their verdicts are the
// first and the second `total` entries of way_hits_; returns total.
int SafetyFilter::way_hits_twice(CollisionChecker& checker, const TeamConfiguration& now,
                                 const TeamConfiguration& ahead, const JointVector& q, const double* action,
                                 double scale) {
  const size_t total = static_cast<size_t>(way_samples(q, action, scale));
  bool* hits = hits_buffer(2 * total);
  checker.moving_arm_collisions_twice(now, ahead, way_.data(), total, hits, hits + total,
                                      static_cast<size_t>(way_substeps_));
  return static_cast<int>(total);
}

// way_hits_ with room for `count` verdicts.
bool* SafetyFilter::hits_buffer(size_t count) {
  if (count > way_hits_capacity_) way_hits_ = std::make_unique<bool[]>(way_hits_capacity_ = count);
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
  TeamConfiguration one = Q.row(self);
  const int samples = way_hits(alone, one, Q.row(self).transpose(), action, scale);
  const bool* hits = way_hits_.get();
  const bool* first = std::find(hits, hits + samples, true);
  JointVector g;
  if (first != hits + samples) {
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
    c.grown = options_.backend == "native" ? detail::make_native_clearance_checker(*c.grown_team, *model_)
                                           : make_collision_checker(*c.grown_team, "native");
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
  // With the native backend the grown checker's verdicts include the arm's own (see Checkers).
  const bool grown_has_own = options_.backend == "native";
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
    // Where no neighbour moved in its last step, ahead is now and its verdicts are now's: the
    // neighbours now alone give the same factor with half the checks.
    bool predicts = options_.lead > 0 && len > 1;
    TeamConfiguration ahead;
    if (predicts) {
      ahead = Q;
      for (int j = 0; j < self; ++j) {
        for (int k = 0; k < kDof; ++k) {
          ahead(j, k) += options_.lead * (Q(j, k) - static_cast<double>(element(seq, j)[obs::kJointsPrev + k]));
        }
      }
      predicts = ahead != Q;
    }
    double* act = actions + static_cast<size_t>(a) * kDof;
    const bool yielded = options_.yield_step > 0 && len > 1 && yielding_action(seq, len, Q, act);
    if (yielded) ++yields_;
    const JointVector q = Q.row(self).transpose();
    // Each way's verdicts (neighbours now or ahead, factor) for contact, for the grown model and
    // for the arm's own (alone: self and ground), computed once per action in one batched query
    // of the moving arm against the others (way_hits: the env step's substeps, then the checked
    // segment's end and interior, never the arm's joints now): 0 not yet, else 1 plus kStep where
    // the step's substeps are free plus kSegment where the segment is.
    constexpr int kStep = 2, kSegment = 4, kWay = kStep | kSegment;
    const int substeps = options_.substeps;
    const size_t factors = options_.scales.size();
    std::vector<signed char> memo(5 * factors, 0);
    CollisionChecker* alone = nullptr;  // the arm by itself (pair_checker's), fetched at first use
    TeamConfiguration own;
    // A way's verdict from its samples' hits (the substeps kept come first).
    const auto verdict = [&](const bool* hits, int samples) {
      const auto none = [](const bool* from, const bool* to) {
        return std::none_of(from, to, [](bool hit) { return hit; });
      };
      const int step = way_substeps_;
      return static_cast<signed char>(1 + (none(hits, hits + step) ? kStep : 0) +
                                      (none(hits + step, hits + samples) ? kSegment : 0));
    };
    const auto verdicts = [&](CollisionChecker& checker, const TeamConfiguration& team, size_t i) {
      const int samples = way_hits(checker, team, q, act, options_.scales[i]);
      return verdict(way_hits_.get(), samples);
    };
    // Whether the `parts` (kStep, kSegment) of a way are free, between the arm and its neighbours
    // (contact's or the grown model's) or of the arm alone (own). The grown model's verdicts
    // against the neighbours now and ahead come from one query of both.
    const auto way_free = [&](bool grown, bool ahead_of, size_t i, int parts) {
      signed char& v = memo[(grown * 2 + ahead_of) * factors + i];
      if (v == 0 && grown && predicts) {
        const int samples = way_hits_twice(*checkers.grown, Q, ahead, q, act, options_.scales[i]);
        memo[2 * factors + i] = verdict(way_hits_.get(), samples);
        memo[3 * factors + i] = verdict(way_hits_.get() + samples, samples);
      } else if (v == 0) {
        v = verdicts(grown ? *checkers.grown : *checkers.contact, ahead_of ? ahead : Q, i);
      }
      return (v & parts) == parts;
    };
    const auto own_way_free = [&](size_t i, int parts) {
      signed char& v = memo[4 * factors + i];
      if (v == 0) {
        if (!alone) {
          alone = &pair_checker(seq, -1, self);
          own = Q.row(self);
        }
        v = verdicts(*alone, own, i);
      }
      return (v & parts) == parts;
    };
    // The rule between arms over the env step's substeps at factor i (with substeps and a
    // clearance), for test `test`: the arm keeps from each neighbour (at its joints now) the
    // clearance plus motion_margin times the farthest any point of the arm has moved since the
    // step began (step_motion), and in test 2, from a neighbour it is within the clearance of
    // now, no less than it is now (less 0.1 mm): an arm within the clearance of one neighbour
    // moves no nearer it, nor within the clearance of another. (With the margin at 1, two arms
    // outside each other's clearance that both move keep it: each leaves room for the other.)
    std::vector<double> now;  // per neighbour, computed at first use
    std::vector<signed char> apart(2 * factors, 0);
    TeamConfiguration pair(2, kDof);
    const double margin = options_.motion_margin;
    const auto keeps_apart = [&](size_t i, int test) {
      signed char& v = apart[(test == 2) * factors + i];
      if (v != 0) return v == 1;
      if (test == 2 && now.empty()) {
        now.resize(self);
        for (int j = 0; j < self; ++j) {
          pair.row(0) = Q.row(self);
          pair.row(1) = Q.row(j);
          now[j] = pair_checker(seq, j, self).arm_distance_within(pair, options_.clearance);
        }
      }
      way_samples(q, act, options_.scales[i]);
      const int kept = way_substeps_;
      if (margin > 0) step_motion(q, kept);
      v = 1;
      for (int j = 0; j < self && v == 1; ++j) {
        CollisionChecker& checker = pair_checker(seq, j, self);
        pair.row(1) = Q.row(j);
        for (int t = 0; t < kept; ++t) {
          double floor = options_.clearance + (margin > 0 ? margin * motion_[t] : 0.0);
          if (test == 2 && now[j] < options_.clearance) floor = now[j] - 1e-4;
          for (int k = 0; k < kDof; ++k) pair(0, k) = way_[static_cast<size_t>(t) * kDof + k];
          if (checker.arm_distance_within(pair, floor) < floor) {
            v = 2;
            break;
          }
        }
      }
      return v == 1;
    };
    // The tests, strictest first: 0, the clearance on the whole way; 1, the clearance on the
    // step's substeps and contact on the segment beyond (with no substeps, contact alone); 2,
    // contact on the whole way. With substeps each also keeps_apart (0 and 1 only with a motion
    // margin: without one the grown model's verdicts are that rule). The clearance test is
    // contact's and the grown model's verdicts both free (where the grown model implies contact
    // between arms: the grown way and the arm's own, the same verdict with one query between
    // arms, and with the native backend one query for both; the grown one first, as the one that
    // blocks where arms are close).
    const bool between_arms = substeps > 0 && checkers.grown;  // keeps_apart applies
    const auto way_passes = [&](int test, bool ahead_of, size_t i) {
      const int kept = test == 0 ? kWay : test == 1 ? kStep : 0;  // the parts that keep the clearance
      bool pass;
      if (kept && grown_implies_contact) {
        pass = way_free(true, ahead_of, i, kept) && (grown_has_own || own_way_free(i, kept)) &&
               (kept == kWay || way_free(false, ahead_of, i, kWay & ~kept));
      } else {
        pass = way_free(false, ahead_of, i, kWay) && (!kept || way_free(true, ahead_of, i, kept));
      }
      if (!pass || !between_arms || (kept && margin == 0)) return pass;
      return keeps_apart(i, test);
    };
    // The first factor that passes, test by test; with ahead_too, against the neighbours both
    // where they are and where they are headed.
    const auto first_passing = [&](bool ahead_too) {
      for (int test = 0; test < 3; ++test) {
        if (test < 2 && !checkers.grown) continue;
        if (test == 1 && substeps == 0) continue;  // the same as test 2
        for (size_t i = 0; i < factors; ++i) {
          if (way_passes(test, false, i) && (!ahead_too || way_passes(test, true, i))) return options_.scales[i];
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
      std::fill(memo.begin(), memo.end(), 0);  // a new action
      std::fill(apart.begin(), apart.end(), 0);
      chosen = passing();
      if (chosen > 0) ++slides_;
    }
    for (int k = 0; k < kDof; ++k) act[k] *= chosen;
    if (applied) applied[a] = chosen;
  }
}

}  // namespace armada
