#include "armada/env/multi_arm_env.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace armada {

namespace {

// |<qa, qb>| between two rotations, from the trace of Ra^T Rb: |<qa, qb>|^2 = (1 + trace) / 4.
// The angle between them is 2 acos of it (orientation_error).
double orientation_cos(const Mat3& a, const Mat3& b) {
  const double trace = a.cwiseProduct(b).sum();
  return std::sqrt(std::clamp((1.0 + trace) * 0.25, 0.0, 1.0));
}
double orientation_error(double cos_half) { return 2.0 * std::acos(cos_half); }

// Whether orientation_error(c) < the tolerance in force, mostly without the arc cosine: acos
// falls with a slope of at least 1, so a c above cos(tolerance / 2) by 1e-9 is within it (its
// half angle is 1e-9 rad or more below half the tolerance, far beyond any rounding), one below
// by as much is not, and only those between get the exact test.
bool orientation_within(EnvData& d, double c) {
  if (d.cos_half_tolerance_of != d.orientation_tolerance) {
    d.cos_half_tolerance = std::cos(0.5 * d.orientation_tolerance);
    d.cos_half_tolerance_of = d.orientation_tolerance;
  }
  constexpr double kMargin = 1e-9;
  if (c > d.cos_half_tolerance + kMargin) return true;
  if (c < d.cos_half_tolerance - kMargin) return false;
  return orientation_error(c) < d.orientation_tolerance;
}

// The orientation errors of the latest judged substep, from the cosines judge kept.
void finish_errors(EnvData& d) {
  for (int i = 0; i < d.num_arms; ++i) d.orientation_error[i] = orientation_error(d.orientation_cos[i]);
}

// Writes a pose of a world transform T expressed in the frame whose inverse is `inv`.
void write_pose(const Transform& inv, const Transform& T, float* out) {
  const Vec3 p = inv.apply(T.t);
  Eigen::Quaterniond q(Mat3(inv.R * T.R));
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  out[0] = static_cast<float>(p.x());
  out[1] = static_cast<float>(p.y());
  out[2] = static_cast<float>(p.z());
  out[3] = static_cast<float>(q.x());
  out[4] = static_cast<float>(q.y());
  out[5] = static_cast<float>(q.z());
  out[6] = static_cast<float>(q.w());
}

// World end-effector transform and reference points of every arm at configuration Q.
void compute_arm_state(const EnvModel& model, EnvData& d, const TeamConfiguration& Q) {
  const ArmModel& arm = *model.arm;
  const auto& points = arm.reference_points();
  const int np = static_cast<int>(points.size());
  for (int i = 0; i < d.num_arms; ++i) {
    forward_kinematics(arm, d.base[i], Q.row(i).transpose(), *d.scratch);
    d.ee[i] = d.scratch->frames[arm.end_effector()];
    for (int k = 0; k < np; ++k) d.links[i * np + k] = d.scratch->frames[points[k].frame].apply(points[k].offset);
  }
}

constexpr int kArcChords = 32;

// Cumulative path length of arm i's end effector along goal -> goal_end at kArcChords + 1
// evenly spaced progress values.
void target_arc_length(const EnvModel& model, EnvData& d, int i, std::vector<double>& out) {
  const ArmModel& arm = *model.arm;
  out.assign(kArcChords + 1, 0.0);
  Vec3 prev = Vec3::Zero();
  for (int k = 0; k <= kArcChords; ++k) {
    const double s = static_cast<double>(k) / kArcChords;
    const JointVector q = (d.task.goal.row(i) + s * (d.task.goal_end.row(i) - d.task.goal.row(i))).transpose();
    forward_kinematics(arm, d.base[i], q, *d.scratch, arm.end_effector() + 1);
    const Vec3 p = d.scratch->frames[arm.end_effector()].t;
    if (k > 0) out[k] = out[k - 1] + (p - prev).norm();
    prev = p;
  }
}

// Targets of a dynamic task after `steps` actions: FK of the composite interpolation goal ->
// goal_end, at the progress where the farthest-travelling target has covered speed * time
// along its path (so it moves at the task's speed), held at goal_end once there.
void update_dynamic_targets(const EnvModel& model, EnvData& d) {
  const double action_dt = model.config.substeps * model.config.substep_dt;
  const std::vector<double>& arc = d.target_arc_length;
  const double covered = d.steps * action_dt * d.task.speed;
  double s = 1.0;
  if (covered < arc.back()) {
    const int k = static_cast<int>(std::upper_bound(arc.begin(), arc.end(), covered) - arc.begin()) - 1;
    const double span = arc[k + 1] - arc[k];
    s = (k + (span > 0 ? (covered - arc[k]) / span : 0.0)) / kArcChords;
  }
  d.q_interp = d.task.goal + s * (d.task.goal_end - d.task.goal);
  const ArmModel& arm = *model.arm;
  for (int i = 0; i < d.num_arms; ++i) {
    forward_kinematics(arm, d.base[i], d.q_interp.row(i).transpose(), *d.scratch, arm.end_effector() + 1);
    d.target[i] = d.scratch->frames[arm.end_effector()];
  }
}

// Collision and reach of every arm at configuration d.q, given the checker's verdict `hit` on
// it and the end effectors' poses in d.ee_now: fills the per-arm flags and errors and returns
// (any collision, all within tolerance).
std::pair<bool, bool> judge(EnvData& d, bool hit) {
  if (hit) d.checker->colliding_arms(d.q, d.collided);
  else std::fill(d.collided.begin(), d.collided.begin() + d.num_arms, 0);
  bool all = true;
  for (int i = 0; i < d.num_arms; ++i) {
    const Transform& ee = d.ee_now[i];
    d.position_error[i] = (ee.t - d.target[i].t).norm();
    d.orientation_cos[i] = orientation_cos(ee.R, d.target[i].R);
    // The orientation errors themselves are computed once the step is judged (finish_errors).
    d.reached[i] = d.position_error[i] < d.position_tolerance && orientation_within(d, d.orientation_cos[i]);
    all = all && d.reached[i];
  }
  return {hit, all};
}

// judge at configuration d.q, after one query for the verdict and the end effectors' poses.
std::pair<bool, bool> evaluate(const EnvModel& model, EnvData& d) {
  return judge(d, d.checker->in_collision_with_pose(d.q, model.arm->end_effector(), d.ee_now));
}

}  // namespace

EnvModel::EnvModel(const EnvConfig& c, const ArmModel& a) : arm(&a), config(c) {
  config.validate();
  if (static_cast<int>(a.reference_points().size()) != obs::kLinkCount) {
    throw std::invalid_argument("env model: expected an arm model with " + std::to_string(obs::kLinkCount) +
                                " reference points (the observation's link positions), got " +
                                std::to_string(a.reference_points().size()));
  }
}

void env_reset(const EnvModel& model, EnvData& d, const Task& task) {
  const int n = static_cast<int>(task.base_poses.size());
  auto bad = [](const std::string& what) { throw std::invalid_argument("env reset: " + what); };
  if (n < 1) bad("expected a task with at least one arm");
  if (task.start.rows() != n || task.goal.rows() != n || static_cast<int>(task.target_poses.size()) != n) {
    bad("expected start, goal and target_poses for each of the " + std::to_string(n) + " arms");
  }
  const bool dynamic = task.speed > 0;
  if (dynamic && task.goal_end.rows() != n) bad("expected goal_end rows for each arm of a dynamic task");
  const ArmModel& arm = *model.arm;
  for (int i = 0; i < n; ++i) {
    if (!arm.within_limits(task.start.row(i).transpose())) {
      bad("expected the start of arm " + std::to_string(i) + " within the joint limits");
    }
  }

  d.task = task;
  ++d.episode;
  d.team = std::make_unique<Team>(arm, task.base_poses);
  if (d.checker) {
    d.past_checks += d.checker->checks(), d.past_exact_queries += d.checker->exact_queries();
    d.past_gjk_queries += d.checker->gjk_queries();
  }
  d.checker = make_collision_checker(*d.team, model.config.collision_backend);
  if (!d.scratch) d.scratch = std::make_unique<ArmData>(arm);
  d.num_arms = n;
  d.capacity = std::max(d.capacity, n);
  const int np = static_cast<int>(arm.reference_points().size());
  d.ee.resize(n);
  d.target.resize(n);
  d.base.resize(n);
  d.base_inv.resize(n);
  d.links.resize(static_cast<size_t>(n) * np);
  d.neighbours.assign(static_cast<size_t>(d.capacity) * d.capacity, -1);
  d.sequence_length.assign(n, 0);
  d.reward.assign(n, 0.0);
  d.collided.assign(n, 0);
  d.reached.assign(n, 0);
  d.position_error.assign(n, 0.0);
  d.orientation_error.assign(n, 0.0);
  d.orientation_cos.assign(n, 1.0);
  d.steps = 0;
  d.done = false;
  d.last = StepOutcome{};
  d.position_tolerance = model.config.position_tolerance;
  d.orientation_tolerance = model.config.orientation_tolerance;

  for (int i = 0; i < n; ++i) {
    d.base[i] = d.team->base(i);
    d.base_inv[i] = d.base[i].inverse();
  }
  d.q = task.start;
  d.q_prev = d.q;
  d.joint_target = d.q;
  d.q_interp = task.goal;

  d.target_arc_length.clear();
  if (dynamic) {
    std::vector<double> arc;
    for (int i = 0; i < n; ++i) {
      target_arc_length(model, d, i, arc);
      if (arc.back() > 1e-9 && (d.target_arc_length.empty() || arc.back() > d.target_arc_length.back())) {
        d.target_arc_length = arc;
      }
    }
  }
  if (!d.target_arc_length.empty()) {
    update_dynamic_targets(model, d);
  } else {
    for (int i = 0; i < n; ++i) d.target[i] = pose_to_transform(task.target_poses[i]);
  }
  compute_arm_state(model, d, d.q);
  d.ee_prev = d.ee;
  d.links_prev = d.links;
  d.target_prev = d.target;

  // Observation neighbourhoods depend only on the bases: sorted by decreasing base distance,
  // the observing arm last.
  std::vector<std::pair<double, int>> order;
  for (int i = 0; i < n; ++i) {
    order.clear();
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const double dist = (d.base[j].t - d.base[i].t).norm();
      if (dist <= model.config.observation_radius) order.emplace_back(dist, j);
    }
    std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    int k = 0;
    for (const auto& o : order) d.neighbours[i * d.capacity + k++] = o.second;
    d.neighbours[i * d.capacity + k++] = i;
    d.sequence_length[i] = k;
  }
  evaluate(model, d);
  finish_errors(d);
}

void joint_substep(const EnvModel& model, TeamConfiguration& q, const TeamConfiguration& target) {
  // The original's effective position control: a proportional move per substep, limited by the
  // joint velocity and then by the joint range.
  const ArmModel& arm = *model.arm;
  const double kp = model.config.kp, dt = model.config.substep_dt;
  for (int i = 0; i < q.rows(); ++i) {
    for (int k = 0; k < kDof; ++k) {
      const double max_move = arm.velocity_limits()[k] * dt;
      const double move = std::clamp(kp * (target(i, k) - q(i, k)), -max_move, max_move);
      q(i, k) = std::clamp(q(i, k) + move, arm.lower()[k], arm.upper()[k]);
    }
  }
}

StepOutcome env_step(const EnvModel& model, EnvData& d, const double* actions) {
  if (d.num_arms == 0) throw std::logic_error("env step: call env_reset first");
  if (d.done) return d.last;
  const EnvConfig& c = model.config;
  const int n = d.num_arms;

  ++d.steps;
  d.q_prev = d.q;
  d.ee_prev = d.ee;
  d.links_prev = d.links;
  d.target_prev = d.target;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < kDof; ++k) {
      double a = actions[i * kDof + k];
      if (!std::isfinite(a)) a = 0;
      d.joint_target(i, k) = d.q(i, k) + std::clamp(a, -c.action_limit, c.action_limit);
    }
  }
  if (!d.target_arc_length.empty()) update_dynamic_targets(model, d);

  std::fill(d.reward.begin(), d.reward.end(), 0.0);
  StepOutcome out;
  // Rewards of one substep judged (hit, all); true when it ends the episode.
  auto substep_ends = [&](bool hit, bool all) {
    for (int i = 0; i < n; ++i) {
      if (d.collided[i]) d.reward[i] += c.collision_penalty;
      if (d.reached[i]) d.reward[i] += c.reach_reward;
      if (all) d.reward[i] += c.team_reward;
    }
    out.collided = hit;
    if (hit || all) {
      out.terminated = true;
      out.success = all && !hit;
    }
    return out.terminated;
  };
  // The joint control does not depend on what the checks find, so the substeps' configurations
  // are known in advance: a checker that checks several configurations per query (a small
  // team's SIMD lanes) gets batch_width of them at once, and they are judged in order, as if
  // one at a time, until one ends the episode.
  const int width = d.checker->batch_width();
  const size_t row = static_cast<size_t>(n) * kDof;
  for (int s = 0; s < c.substeps;) {
    const int m = std::min(width, c.substeps - s);
    if (m < 2) {
      joint_substep(model, d.q, d.joint_target);
      const auto [hit, all] = evaluate(model, d);
      if (substep_ends(hit, all)) break;
      ++s;
      continue;
    }
    d.substep_q.resize(m * row);
    if (d.substep_hit_capacity < m) d.substep_hit.reset(new bool[m]), d.substep_hit_capacity = m;
    // d.q runs ahead through the batch here; the judging below sets it to each substep in turn.
    for (int k = 0; k < m; ++k) {
      joint_substep(model, d.q, d.joint_target);
      std::copy(d.q.data(), d.q.data() + row, d.substep_q.data() + k * row);
    }
    d.checker->in_collision_batch_with_pose(d.substep_q.data(), static_cast<size_t>(m), model.arm->end_effector(),
                                            d.substep_hit.get(), d.substep_ee);
    bool ended = false;
    for (int k = 0; k < m && !ended; ++k) {
      d.q = Eigen::Map<const TeamConfiguration>(d.substep_q.data() + k * row, n, kDof);
      std::copy(d.substep_ee.begin() + k * n, d.substep_ee.begin() + (k + 1) * n, d.ee_now.begin());
      const auto [hit, all] = judge(d, d.substep_hit[k]);
      ended = substep_ends(hit, all);
    }
    if (ended) break;
    s += m;
  }
  finish_errors(d);
  compute_arm_state(model, d, d.q);
  out.truncated = !out.terminated && d.steps >= c.max_steps;
  d.done = out.terminated || out.truncated;
  d.last = out;
  return out;
}

void env_observe(const EnvModel& model, const EnvData& d, float* out, int seq_capacity, std::int32_t* lengths) {
  const int n = d.num_arms;
  if (seq_capacity < n) throw std::invalid_argument("env observe: expected seq_capacity >= the arm count");
  const int np = static_cast<int>(model.arm->reference_points().size());
  const size_t row = static_cast<size_t>(seq_capacity) * obs::kElementSize;
  // What the cache holds of this episode: every field of this step, or the t fields of the
  // previous step (this step's t-1 fields) and the fields that hold for the episode.
  EnvData::ObservationCache& cache = d.observation_cache;
  const size_t cached = static_cast<size_t>(n) * n * obs::kElementSize;
  const bool episode = cache.episode == d.episode && cache.elements.size() == cached;
  const bool same = episode && cache.steps == d.steps;
  const bool next = episode && cache.steps == d.steps - 1;
  const bool fixed_targets = d.target_arc_length.empty();
  if (!episode) cache.elements.assign(cached, 0.0f);
  for (int i = 0; i < n; ++i) {
    float* seq = out + i * row;
    const Transform& inv = d.base_inv[i];
    const int len = d.sequence_length[i];
    lengths[i] = len;
    for (int k = 0; k < len; ++k) {
      const int j = d.neighbours[i * d.capacity + k];
      float* e = seq + k * obs::kElementSize;
      float* c = cache.elements.data() + (static_cast<size_t>(i) * n + k) * obs::kElementSize;
      // `size` cached floats from offset `from` of the element to offset `to` of this one.
      auto reuse = [&](int from, int to, int size) { std::copy(c + from, c + from + size, e + to); };
      if (same) {
        reuse(0, 0, obs::kElementSize);
        continue;
      }
      for (int m = 0; m < kDof; ++m) {
        e[obs::kJointsPrev + m] = static_cast<float>(d.q_prev(j, m));
        e[obs::kJoints + m] = static_cast<float>(d.q(j, m));
      }
      if (next) {
        // The previous step's t is this step's t-1 (env_step moves every "now" to "prev").
        reuse(obs::kEndEffector, obs::kEndEffectorPrev, 7);
        reuse(obs::kTarget, obs::kTargetPrev, 7);
        reuse(obs::kLinks, obs::kLinksPrev, 3 * np);
      } else {
        write_pose(inv, d.ee_prev[j], e + obs::kEndEffectorPrev);
        write_pose(inv, d.target_prev[j], e + obs::kTargetPrev);
        for (int p = 0; p < np; ++p) {
          const Vec3 a = inv.apply(d.links_prev[j * np + p]);
          for (int m = 0; m < 3; ++m) e[obs::kLinksPrev + 3 * p + m] = static_cast<float>(a[m]);
        }
      }
      write_pose(inv, d.ee[j], e + obs::kEndEffector);
      if (episode && fixed_targets) {
        reuse(obs::kTarget, obs::kTarget, 7);
      } else {
        write_pose(inv, d.target[j], e + obs::kTarget);
      }
      for (int p = 0; p < np; ++p) {
        const Vec3 b = inv.apply(d.links[j * np + p]);
        for (int m = 0; m < 3; ++m) e[obs::kLinks + 3 * p + m] = static_cast<float>(b[m]);
      }
      if (episode) {
        reuse(obs::kBase, obs::kBase, 7);
      } else {
        write_pose(inv, d.base[j], e + obs::kBase);
      }
      std::copy(e, e + obs::kElementSize, c);
    }
    std::fill(seq + len * obs::kElementSize, seq + row, 0.0f);
  }
  cache.episode = d.episode;
  cache.steps = d.steps;
}

StepOutcome MultiArmEnv::step(const TeamConfiguration& actions) {
  if (actions.rows() != data_.num_arms) {
    throw std::invalid_argument("env step: expected " + std::to_string(data_.num_arms) + " x 6 actions, got " +
                                std::to_string(actions.rows()) + " rows");
  }
  return env_step(model_, data_, actions.data());
}

void MultiArmEnv::observe(std::vector<float>& out, std::vector<std::int32_t>& lengths) const {
  const int n = data_.num_arms;
  out.assign(static_cast<size_t>(n) * n * obs::kElementSize, 0.0f);
  lengths.assign(n, 0);
  env_observe(model_, data_, out.data(), n, lengths.data());
}

}  // namespace armada
