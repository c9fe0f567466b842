#include "armada/collision/collision_checker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "collision/backends.hpp"

namespace armada {

void detail::check_team_configuration(int arms, const TeamConfiguration& Q) {
  if (Q.rows() != arms) {
    throw std::invalid_argument("expected a configuration of " + std::to_string(arms) + " arms (one row each), got " +
                                std::to_string(Q.rows()));
  }
}

TeamCapsules::TeamCapsules(const Team& team, bool exact_pairs) {
  const ArmModel& m = team.model();
  per_arm = static_cast<int>(m.capsules().size());
  const size_t total = static_cast<size_t>(per_arm) * team.size();
  for (auto* v : {&ax, &ay, &az, &bx, &by, &bz, &r}) v->assign(total, 0.0);
  const auto& caps = m.capsules();
  for (int i = 0; i < per_arm; ++i) {
    for (int j = i + 1; j < per_arm; ++j) {
      // Pairs the model proves apart are left out: their capsules may overlap, their links cannot.
      const int fi = caps[i].frame, fj = caps[j].frame;
      if (m.is_excluded_pair(fi, fj) || m.is_never_in_contact(fi, fj)) continue;
      if (!exact_pairs && m.is_capsule_excluded_pair(fi, fj)) continue;
      self_pairs.emplace_back(i, j);
    }
    const auto& ex = m.ground_excluded();
    if (std::find(ex.begin(), ex.end(), caps[i].frame) == ex.end()) ground_capsules.push_back(i);
  }
  for (int i = 0; i < team.size(); ++i) {
    for (int j = i + 1; j < team.size(); ++j) {
      if (team.may_interact(i, j)) arm_pairs.emplace_back(i, j);
    }
  }
  ground_height = m.ground_height();
}

void TeamCapsules::update(const Team& team, const TeamConfiguration& Q, ArmData& scratch) {
  detail::check_team_configuration(team.size(), Q);
  for (int arm = 0; arm < team.size(); ++arm) update_arm(team, arm, Q.row(arm).transpose(), scratch);
}

void TeamCapsules::update_arm(const Team& team, int arm, const JointVector& q, ArmData& scratch) {
  const ArmModel& m = team.model();
  const auto& caps = m.capsules();
  forward_kinematics(m, team.base(arm), q, scratch, m.collision_frame_count());
  for (int c = 0; c < per_arm; ++c) {
    const size_t k = static_cast<size_t>(arm) * per_arm + c;
    const Transform& T = scratch.frames[caps[c].frame];
    const Vec3 a = T.apply(caps[c].a), b = T.apply(caps[c].b);
    ax[k] = a.x(), ay[k] = a.y(), az[k] = a.z();
    bx[k] = b.x(), by[k] = b.y(), bz[k] = b.z();
    r[k] = caps[c].radius;
  }
}

int CollisionChecker::motion_samples(const TeamConfiguration& Qa, const TeamConfiguration& Qb, double resolution,
                                     bool check_start, std::vector<int>& order) const {
  if (!(resolution > 0)) throw std::invalid_argument("expected a positive resolution");
  detail::check_team_configuration(team_.size(), Qa);
  detail::check_team_configuration(team_.size(), Qb);
  const double span = (Qb - Qa).cwiseAbs().maxCoeff();
  const int steps = std::max(1, static_cast<int>(std::ceil(span / resolution)));
  // Ends first, then the samples in bisection order: collisions are found sooner on average
  // than by walking the edge from one end (as OMPL's DiscreteMotionValidator does).
  order.clear();
  order.push_back(steps);
  if (check_start) order.push_back(0);
  for (int stride = 1 << static_cast<int>(std::ceil(std::log2(steps))); stride >= 1; stride >>= 1) {
    for (int i = stride; i < steps; i += 2 * stride) order.push_back(i);
  }
  return steps;
}

void CollisionChecker::motion_sample(const TeamConfiguration& Qa, const TeamConfiguration& Qb, int i, int steps,
                                     TeamConfiguration& out) {
  if (i == steps) {
    out = Qb;
  } else if (i == 0) {
    out = Qa;
  } else {
    out = Qa + (Qb - Qa) * (static_cast<double>(i) / steps);
  }
}

void detail::check_pose_frame(const ArmModel& model, int frame) {
  const int count = static_cast<int>(model.frames().size());
  if (frame < 0 || frame >= count) {
    throw std::invalid_argument("expected a frame index in [0, " + std::to_string(count) + "), got " +
                                std::to_string(frame));
  }
}

void CollisionChecker::in_collision_batch(const double* Q, std::size_t count, bool* out) {
  const int n = team_.size();
  TeamConfiguration q(n, kDof);
  for (std::size_t b = 0; b < count; ++b) {
    q = Eigen::Map<const TeamConfiguration>(Q + b * static_cast<std::size_t>(n) * kDof, n, kDof);
    out[b] = in_collision(q);
  }
}

void CollisionChecker::moving_arm_collisions(const TeamConfiguration& Q, const double* samples, std::size_t count,
                                             bool* out, std::size_t /*range_end: every verdict is exact here*/) {
  detail::check_team_configuration(team_.size(), Q);
  const int last = team_.size() - 1;
  TeamConfiguration q = Q;
  std::vector<char> colliding;
  for (std::size_t b = 0; b < count; ++b) {
    for (int k = 0; k < kDof; ++k) q(last, k) = samples[b * kDof + k];
    colliding_arms(q, colliding);
    out[b] = colliding[last] != 0;
  }
}

void CollisionChecker::moving_arm_collisions_twice(const TeamConfiguration& Qa, const TeamConfiguration& Qb,
                                                   const double* samples, std::size_t count, bool* out_a, bool* out_b,
                                                   std::size_t range_end) {
  moving_arm_collisions(Qa, samples, count, out_a, range_end);
  moving_arm_collisions(Qb, samples, count, out_b, range_end);
}

void CollisionChecker::in_collision_batch_with_pose(const double* Q, std::size_t count, int frame, bool* out,
                                                   std::vector<Transform>& poses) {
  detail::check_pose_frame(team_.model(), frame);
  const int n = team_.size();
  TeamConfiguration q(n, kDof);
  std::vector<Transform> one;
  poses.resize(count * static_cast<std::size_t>(n));
  for (std::size_t b = 0; b < count; ++b) {
    q = Eigen::Map<const TeamConfiguration>(Q + b * static_cast<std::size_t>(n) * kDof, n, kDof);
    out[b] = in_collision_with_pose(q, frame, one);
    std::copy(one.begin(), one.end(), poses.begin() + static_cast<std::ptrdiff_t>(b * n));
  }
}

bool CollisionChecker::in_collision_with_pose(const TeamConfiguration& Q, int frame, std::vector<Transform>& poses) {
  const ArmModel& model = team_.model();
  detail::check_pose_frame(model, frame);
  detail::check_team_configuration(team_.size(), Q);
  if (!pose_scratch_) pose_scratch_ = std::make_unique<ArmData>(model);
  poses.resize(team_.size());
  for (int i = 0; i < team_.size(); ++i) {
    forward_kinematics(model, team_.base(i), Q.row(i).transpose(), *pose_scratch_, frame + 1);
    poses[i] = pose_scratch_->frames[frame];
  }
  return in_collision(Q);
}

bool CollisionChecker::motion_in_collision(const TeamConfiguration& Qa, const TeamConfiguration& Qb,
                                           double resolution, bool check_start) {
  const int steps = motion_samples(Qa, Qb, resolution, check_start, motion_order_);
  for (int i : motion_order_) {
    motion_sample(Qa, Qb, i, steps, motion_scratch_);
    if (in_collision(motion_scratch_)) return true;
  }
  return false;
}

namespace {

// The exact verdict of a checker of the team, or'ed with that of a native checker on a team of
// the model grown by half the clearance and checked between arms only.
class ClearanceChecker final : public CollisionChecker {
 public:
  ClearanceChecker(const Team& team, const std::string& backend, std::shared_ptr<const ArmModel> grown)
      : CollisionChecker(team),
        base_(make_collision_checker(team, backend)),
        grown_model_(std::move(grown)),
        grown_team_(std::make_unique<Team>(*grown_model_, base_poses(team))),
        grown_(make_collision_checker(*grown_team_, "native")) {}

  bool in_collision(const TeamConfiguration& Q) override {
    const bool hit = base_->in_collision(Q) || grown_->in_collision(Q);
    sync();
    return hit;
  }
  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    bool hit = base_->colliding_arms(Q, colliding);
    std::vector<char>& near = scratch_;
    if (grown_->colliding_arms(Q, near)) {
      hit = true;
      for (size_t i = 0; i < colliding.size(); ++i) colliding[i] = static_cast<char>(colliding[i] || near[i]);
    }
    sync();
    return hit;
  }
  // Each of the two is exact up to its first hit of a range (range_end), so their union is up to
  // the earlier of the two.
  void moving_arm_collisions(const TeamConfiguration& Q, const double* samples, std::size_t count, bool* out,
                             std::size_t range_end = 0) override {
    base_->moving_arm_collisions(Q, samples, count, out, range_end);
    if (count > near_capacity_) near_flags_ = std::make_unique<bool[]>(near_capacity_ = count);
    grown_->moving_arm_collisions(Q, samples, count, near_flags_.get(), range_end);
    for (std::size_t b = 0; b < count; ++b) out[b] = out[b] || near_flags_[b];
    sync();
  }
  double min_distance(const TeamConfiguration& Q) override {
    // The grown team's separations are the arms' less the clearance.
    const double d = std::min(base_->min_distance(Q), grown_->min_distance(Q));
    sync();
    return d;
  }
  double arm_distance(const TeamConfiguration& Q) override {
    // As min_distance, between arms only.
    const double d = std::min(base_->arm_distance(Q), grown_->arm_distance(Q));
    sync();
    return d;
  }
  double arm_distance_within(const TeamConfiguration& Q, double cap) override {
    // The min of two answers, each exact at or below cap and above cap elsewhere.
    const double d = std::min(base_->arm_distance_within(Q, cap), grown_->arm_distance_within(Q, cap));
    sync();
    return d;
  }
  bool motion_in_collision(const TeamConfiguration& Qa, const TeamConfiguration& Qb, double resolution,
                           bool check_start) override {
    const bool hit = base_->motion_in_collision(Qa, Qb, resolution, check_start) ||
                     grown_->motion_in_collision(Qa, Qb, resolution, check_start);
    sync();
    return hit;
  }
  const char* backend() const override { return "clearance"; }

 private:
  static std::vector<Pose> base_poses(const Team& team) {
    std::vector<Pose> poses;
    for (int i = 0; i < team.size(); ++i) poses.push_back(team.base_pose(i));
    return poses;
  }
  // The base checker's counters are this one's (the grown checker's are its overhead).
  void sync() {
    checks_ = base_->checks();
    exact_queries_ = base_->exact_queries();
    gjk_queries_ = base_->gjk_queries();
  }

  std::unique_ptr<CollisionChecker> base_;
  std::shared_ptr<const ArmModel> grown_model_;
  std::unique_ptr<Team> grown_team_;
  std::unique_ptr<CollisionChecker> grown_;
  std::vector<char> scratch_;
  std::unique_ptr<bool[]> near_flags_;  // the grown checker's verdicts of moving_arm_collisions
  std::size_t near_capacity_ = 0;
};

}  // namespace

namespace {
void check_clearance(double clearance) {
  if (!std::isfinite(clearance) || clearance < 0) {
    throw std::invalid_argument("make_clearance_checker: expected a finite clearance >= 0 m, got " +
                                std::to_string(clearance));
  }
}
}  // namespace

std::shared_ptr<const ArmModel> clearance_model(const ArmModel& model, double clearance) {
  check_clearance(clearance);
  return std::make_shared<const ArmModel>(model.inflated(0.5 * clearance, true));
}

std::unique_ptr<CollisionChecker> make_clearance_checker(const Team& team, double clearance,
                                                         const std::string& backend) {
  check_clearance(clearance);
  if (clearance == 0) return make_collision_checker(team, backend);
  return std::make_unique<ClearanceChecker>(team, backend, clearance_model(team.model(), clearance));
}


std::vector<std::string> available_collision_backends() {
  std::vector<std::string> names{"native", "capsules"};
#ifdef ARMADA_WITH_BULLET
  names.emplace_back("exact");
#endif
#ifdef ARMADA_WITH_FCL
  names.emplace_back("fcl");
#endif
#ifdef ARMADA_WITH_BULLET
  names.emplace_back("bullet");
#endif
  return names;
}

std::unique_ptr<CollisionChecker> make_collision_checker(const Team& team, const std::string& backend) {
  if (backend == "native") return detail::make_native_checker(team, true);
  if (backend == "capsules") return detail::make_native_checker(team, false);
#ifdef ARMADA_WITH_BULLET
  if (backend == "exact") return detail::make_exact_checker(team);
#endif
#ifdef ARMADA_WITH_FCL
  if (backend == "fcl") return detail::make_fcl_checker(team);
#endif
#ifdef ARMADA_WITH_BULLET
  if (backend == "bullet") return detail::make_bullet_checker(team);
#endif
  std::string names;
  for (const auto& n : available_collision_backends()) names += (names.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown collision backend '" + backend + "': expected one of " + names);
}

}  // namespace armada
