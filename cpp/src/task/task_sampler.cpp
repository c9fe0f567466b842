#include "armada/task/task_sampler.hpp"

#include <algorithm>
#include <atomic>
#include <memory>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "armada/collision/collision_checker.hpp"

namespace armada {

std::uint64_t task_seed(std::uint64_t seed, std::uint64_t index) {
  // SplitMix64 over the pair: independent streams per task.
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + index + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double layout_difficulty(const std::vector<Pose>& base_poses, double radius, int grid) {
  if (grid < 2) throw std::invalid_argument("expected a difficulty grid of at least 2 points per axis");
  // Cell centres of a grid over [-r, r]^2 x [0, r] that lie in the upper hemisphere.
  std::vector<Vec3> points;
  const double h = 2.0 * radius / grid;
  for (int i = 0; i < grid; ++i) {
    for (int j = 0; j < grid; ++j) {
      for (int k = 0; k < grid / 2; ++k) {
        const Vec3 p(-radius + (i + 0.5) * h, -radius + (j + 0.5) * h, (k + 0.5) * h);
        if (p.norm() <= radius) points.push_back(p);
      }
    }
  }
  std::vector<Transform> bases;
  for (const auto& p : base_poses) bases.push_back(pose_to_transform(p));
  double worst = 0;
  const double r2 = radius * radius;
  for (size_t a = 0; a < bases.size(); ++a) {
    std::vector<Vec3> others;
    for (size_t b = 0; b < bases.size(); ++b) {
      if (b != a && (bases[b].t - bases[a].t).norm() < 2 * radius) others.push_back(bases[b].t);
    }
    if (others.empty()) continue;
    size_t inside = 0;
    for (const auto& p : points) {
      const Vec3 w = bases[a].apply(p);
      for (const auto& o : others) {
        if ((w - o).squaredNorm() < r2) {
          ++inside;
          break;
        }
      }
    }
    worst = std::max(worst, static_cast<double>(inside) / static_cast<double>(points.size()));
  }
  return worst;
}

bool random_walk_layout(int n, const TaskSamplerOptions& o, std::mt19937_64& rng, std::vector<Pose>& out) {
  std::uniform_real_distribution<double> step(-o.base_step, o.base_step), yaw(0.0, 2.0 * M_PI);
  std::vector<Vec3> c{Vec3::Zero()};
  for (int tries = 0; static_cast<int>(c.size()) < n; ++tries) {
    if (tries > 1000 * n) return false;
    const Vec3 next = c.back() + Vec3(step(rng), step(rng), 0.0);
    bool ok = true;
    for (const auto& p : c) ok &= (p - next).norm() > o.min_base_distance;
    if (ok) c.push_back(next);
  }
  out.clear();
  for (const auto& p : c) {
    const double th = yaw(rng);
    Pose pose;
    pose << p, 0.0, 0.0, std::sin(th / 2), std::cos(th / 2);
    out.push_back(pose);
  }
  return true;
}

namespace {

// One configuration of the team from IK toward random points of each arm's hemisphere, seeded
// at home. An arm whose IK fails, or whose solution touches itself or the ground, draws a new
// point: those events concern one arm only, so rejecting them arm by arm and then rejecting the
// whole set for arm-arm contact samples exactly the distribution of whole-set rejection, far
// faster. Returns false when an arm finds no such point in `tries` draws.
bool random_configuration(const Team& team, const std::vector<std::unique_ptr<CollisionChecker>>& single,
                          const TaskSamplerOptions& o, std::mt19937_64& rng, TeamConfiguration& Q) {
  const ArmModel& m = team.model();
  std::uniform_real_distribution<double> u(0.0, 1.0);
  IkOptions ik;
  ik.position_only = true;
  ik.position_tolerance = 1e-3;
  ik.max_iterations = o.ik_iterations;
  Q.resize(team.size(), kDof);
  TeamConfiguration one(1, kDof);
  constexpr int tries = 100;
  for (int i = 0; i < team.size(); ++i) {
    bool found = false;
    for (int t = 0; t < tries && !found; ++t) {
      const double r = o.workspace_radius * std::sqrt(u(rng));
      const double azimuth = 2.0 * M_PI * u(rng), elevation = 0.5 * M_PI * u(rng);
      const Vec3 local(r * std::cos(elevation) * std::cos(azimuth), r * std::cos(elevation) * std::sin(azimuth),
                       r * std::sin(elevation));
      Pose target = Pose::Zero();
      target.head<3>() = team.base(i).apply(local);
      target[6] = 1.0;
      const IkResult res = inverse_kinematics(m, team.base(i), target, m.home(), ik);
      if (!res.success) continue;
      one.row(0) = res.q.transpose();
      if (single[i]->in_collision(one)) continue;
      Q.row(i) = one.row(0);
      found = true;
    }
    if (!found) return false;
  }
  return true;
}

}  // namespace

Task sample_task(const ArmModel& model, int num_arms, bool dynamic, std::uint64_t seed,
                 const TaskSamplerOptions& o) {
  if (num_arms < 1) throw std::invalid_argument("expected at least 1 arm, got " + std::to_string(num_arms));
  std::mt19937_64 rng(seed);
  Task task;
  std::vector<Pose> bases;
  for (int layout = 0; layout < o.max_layouts && !task.valid; ++layout) {
    if (!random_walk_layout(num_arms, o, rng, bases)) continue;
    const Team team(model, bases);
    auto checker = make_collision_checker(team, "native");
    std::vector<std::unique_ptr<CollisionChecker>> single;
    for (const auto& b : bases) single.push_back(make_collision_checker(Team(model, {b}), "native"));
    TeamConfiguration Q[3];
    for (int attempt = 0; attempt < o.attempts_per_layout; ++attempt) {
      bool ok = true;
      for (int k = 0; k < 3 && ok; ++k) {
        ok = random_configuration(team, single, o, rng, Q[k]) && !checker->in_collision(Q[k]);
      }
      if (!ok) continue;
      task.base_poses = bases;
      task.start = Q[0];
      task.goal = Q[1];
      task.goal_end = dynamic ? Q[2] : Q[1];
      task.valid = true;
      break;
    }
  }
  if (!task.valid) return task;
  task.target_poses.clear();
  for (int i = 0; i < num_arms; ++i) {
    task.target_poses.push_back(end_effector_pose(model, pose_to_transform(task.base_poses[i]),
                                                  task.goal.row(i).transpose()));
  }
  if (dynamic) {
    std::uniform_real_distribution<double> speed(o.min_speed, o.max_speed);
    task.speed = speed(rng);
  }
  task.difficulty = layout_difficulty(task.base_poses, o.workspace_radius, o.difficulty_grid);
  return task;
}

std::vector<Task> sample_tasks(const ArmModel& model, std::uint64_t first, std::uint64_t count, int arms_min,
                               int arms_max, bool dynamic, std::uint64_t seed, int threads,
                               const TaskSamplerOptions& options) {
  if (arms_min < 1 || arms_max < arms_min) {
    throw std::invalid_argument("expected 1 <= arms_min <= arms_max, got " + std::to_string(arms_min) + ".." +
                                std::to_string(arms_max));
  }
  std::vector<Task> tasks(count);
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  std::atomic<std::uint64_t> next{0};
  auto work = [&] {
    for (std::uint64_t i; (i = next.fetch_add(1)) < count;) {
      const std::uint64_t index = first + i;
      const int arms = arms_min + static_cast<int>(index % static_cast<std::uint64_t>(arms_max - arms_min + 1));
      tasks[i] = sample_task(model, arms, dynamic, task_seed(seed, index), options);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  return tasks;
}

}  // namespace armada
