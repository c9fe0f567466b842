#include "armada/task/task_sampler.hpp"

#include <algorithm>
#include <atomic>
#include <memory>
#include <sstream>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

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

bool is_workcell(const TaskSamplerOptions& o) {
  if (o.layout == "random") return false;
  if (o.layout == "line" || o.layout == "rows" || o.layout == "grid" || o.layout == "ring") return true;
  throw std::invalid_argument("unknown layout '" + o.layout + "'; expected random, line, rows, grid or ring");
}

namespace {

std::string metres(double x) {
  std::ostringstream s;
  s << x << " m";
  return s.str();
}

// Rows and bases per row of a workcell of n arms (check_layout has passed).
std::pair<int, int> cell_shape(int n, const TaskSamplerOptions& o) {
  if (o.layout == "ring") return {1, n};
  if (o.layout == "line") return {1, o.columns > 0 ? o.columns : n};
  int rows = o.rows, columns = o.columns;
  if (rows <= 0 && columns <= 0) {
    if (o.layout == "rows") {
      rows = 2;
    } else {
      columns = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
    }
  }
  if (columns <= 0) columns = (n + rows - 1) / rows;
  if (rows <= 0) rows = (n + columns - 1) / columns;
  return {rows, columns};
}

}  // namespace

void check_layout(int n, const TaskSamplerOptions& o) {
  if (n < 1) throw std::invalid_argument("expected at least 1 arm, got " + std::to_string(n));
  if (!(o.ik_seed_spread >= 0) || !std::isfinite(o.ik_seed_spread)) {
    throw std::invalid_argument("expected an IK seed spread >= 0 rad (ik_seed_spread), got " +
                                std::to_string(o.ik_seed_spread));
  }
  if (!is_workcell(o)) {
    if (o.rows != 0 || o.columns != 0) {
      throw std::invalid_argument("the random layout takes no rows or columns (they place a workcell's bases)");
    }
    return;
  }
  const std::string name = "a " + o.layout + " layout";
  if (!(o.spacing >= o.min_base_distance) || !std::isfinite(o.spacing)) {
    throw std::invalid_argument("spacing " + metres(o.spacing) + " is below the " + metres(o.min_base_distance) +
                                " that two bases need (min_base_distance): the bases would overlap");
  }
  if (o.rows < 0 || o.columns < 0) throw std::invalid_argument("rows and columns must be >= 0 (0: as the arms need)");
  if (o.layout == "ring" && (o.rows != 0 || o.columns != 0)) {
    throw std::invalid_argument("a ring layout takes no rows or columns: its arms sit on one circle");
  }
  if (o.layout == "line" && o.rows > 1) {
    throw std::invalid_argument(name + " has one row, not " + std::to_string(o.rows) + " (use rows or grid)");
  }
  const auto [rows, columns] = cell_shape(n, o);
  if (static_cast<long long>(rows) * columns < n) {
    throw std::invalid_argument(name + " of " + std::to_string(rows) + " row(s) of " + std::to_string(columns) +
                                " holds " + std::to_string(rows * columns) + " arms, not " + std::to_string(n));
  }
}

std::vector<Pose> workcell_layout(int n, const TaskSamplerOptions& o) {
  check_layout(n, o);
  if (!is_workcell(o)) throw std::invalid_argument("the random layout is drawn, not fixed (random_walk_layout)");
  std::vector<Pose> out;
  const auto pose_at = [&](double x, double y, double yaw) {
    Pose p;
    p << x, y, 0.0, 0.0, 0.0, std::sin(yaw / 2), std::cos(yaw / 2);
    out.push_back(p);
  };
  if (o.layout == "ring") {
    const double radius = n > 1 ? o.spacing / (2.0 * std::sin(M_PI / n)) : 0.0;
    for (int k = 0; k < n; ++k) {
      const double angle = 2.0 * M_PI * k / n;
      pose_at(radius * std::cos(angle), radius * std::sin(angle), angle + M_PI);
    }
    return out;
  }
  const int columns = cell_shape(n, o).second;
  const int used_rows = (n + columns - 1) / columns;
  for (int k = 0; k < n; ++k) {
    const int row = k / columns, column = k % columns;
    const int in_row = std::min(columns, n - row * columns);
    const double x = (column - 0.5 * (in_row - 1)) * o.spacing, y = (row - 0.5 * (used_rows - 1)) * o.spacing;
    const double yaw = o.layout == "rows" ? (row % 2 == 0 ? 0.5 * M_PI : -0.5 * M_PI) : 0.0;
    pose_at(x, y, yaw);
  }
  return out;
}

namespace {

// Whether world point p lies within `radius` of another base than `self`'s.
bool in_shared_space(const std::vector<Transform>& bases, int self, const Vec3& p, double radius) {
  for (size_t b = 0; b < bases.size(); ++b) {
    if (static_cast<int>(b) != self && (bases[b].t - p).squaredNorm() < radius * radius) return true;
  }
  return false;
}

// A workcell arm's neighbours drawn before it (bases within two reaches), a checker of them and
// the arm (the arm last), and whether its points must lie in the shared space.
struct CellArm {
  std::vector<int> before;
  std::unique_ptr<CollisionChecker> checker;
  bool shared = false;
};

// Bases farther apart than this cannot touch (two UR5 reaches with the tool, with a margin).
constexpr double kTouchDistance = 2.2;

std::vector<CellArm> cell_arms(const ArmModel& model, const std::vector<Pose>& bases, const TaskSamplerOptions& o) {
  std::vector<CellArm> cell(bases.size());
  std::vector<Transform> world;
  for (const auto& p : bases) world.push_back(pose_to_transform(p));
  for (size_t i = 0; i < bases.size(); ++i) {
    std::vector<Pose> team;
    for (size_t j = 0; j < bases.size(); ++j) {
      const double d = (world[j].t - world[i].t).norm();
      if (j != i && d < 2 * o.workspace_radius) cell[i].shared = o.shared_targets;
      if (j < i && d < kTouchDistance) {
        cell[i].before.push_back(static_cast<int>(j));
        team.push_back(bases[j]);
      }
    }
    team.push_back(bases[i]);
    if (!cell[i].before.empty()) cell[i].checker = make_collision_checker(Team(model, team), "native");
  }
  return cell;
}

// One configuration of the team from IK toward random points of each arm's hemisphere, seeded
// at home (or near it: ik_seed_spread). An arm whose IK fails, or whose solution touches itself or the ground, draws a new
// point: those events concern one arm only, so rejecting them arm by arm and then rejecting the
// whole set for arm-arm contact samples exactly the distribution of whole-set rejection, far
// faster. Returns false when an arm finds no such point in `tries` draws.
// `cell` (workcell layouts): arms are drawn in order, each free of the arms before it, and
// with points in the shared space where CellArm::shared says.
bool random_configuration(const Team& team, const std::vector<std::unique_ptr<CollisionChecker>>& single,
                          const TaskSamplerOptions& o, std::mt19937_64& rng, TeamConfiguration& Q,
                          const std::vector<CellArm>* cell = nullptr) {
  const ArmModel& m = team.model();
  std::uniform_real_distribution<double> u(0.0, 1.0);
  IkOptions ik;
  ik.position_only = true;
  ik.position_tolerance = 1e-3;
  ik.max_iterations = o.ik_iterations;
  Q.resize(team.size(), kDof);
  TeamConfiguration one(1, kDof);
  const int tries = cell ? 1000 : 100;
  std::vector<Transform> bases;
  for (int i = 0; cell && i < team.size(); ++i) bases.push_back(team.base(i));
  TeamConfiguration near;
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
      if (cell && (*cell)[i].shared && !in_shared_space(bases, i, target.head<3>(), o.workspace_radius)) continue;
      JointVector seed = m.home();
      for (int j = 0; o.ik_seed_spread > 0 && j < kDof; ++j) {
        seed[j] = std::clamp(seed[j] + o.ik_seed_spread * (2.0 * u(rng) - 1.0), m.lower()[j], m.upper()[j]);
      }
      const IkResult res = inverse_kinematics(m, team.base(i), target, seed, ik);
      if (!res.success) continue;
      one.row(0) = res.q.transpose();
      if (single[i]->in_collision(one)) continue;
      if (cell && (*cell)[i].checker) {
        const CellArm& arm = (*cell)[i];
        near.resize(static_cast<int>(arm.before.size()) + 1, kDof);
        for (size_t j = 0; j < arm.before.size(); ++j) near.row(static_cast<int>(j)) = Q.row(arm.before[j]);
        near.row(static_cast<int>(arm.before.size())) = one.row(0);
        if (arm.checker->in_collision(near)) continue;
      }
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
  check_layout(num_arms, o);
  std::mt19937_64 rng(seed);
  Task task;
  std::vector<Pose> bases;
  const auto single_checkers = [&] {
    std::vector<std::unique_ptr<CollisionChecker>> single;
    for (const auto& b : bases) single.push_back(make_collision_checker(Team(model, {b}), "native"));
    return single;
  };
  // Start, goal and the goal path's end, each drawn by `draw(Q)`; true once all three are found.
  const auto draw_task = [&](const auto& draw) {
    TeamConfiguration Q[3];
    for (int k = 0; k < 3; ++k) {
      if (!draw(Q[k])) return false;
    }
    task.base_poses = bases;
    task.start = Q[0];
    task.goal = Q[1];
    task.goal_end = dynamic ? Q[2] : Q[1];
    task.valid = true;
    return true;
  };
  if (is_workcell(o)) {
    bases = workcell_layout(num_arms, o);
    const Team team(model, bases);
    const auto single = single_checkers();
    const std::vector<CellArm> cell = cell_arms(model, bases, o);
    const auto draw = [&](TeamConfiguration& Q) { return random_configuration(team, single, o, rng, Q, &cell); };
    for (int attempt = 0; attempt < o.max_layouts; ++attempt) {
      if (draw_task(draw)) break;
    }
  }
  for (int layout = 0; layout < o.max_layouts && !task.valid && !is_workcell(o); ++layout) {
    if (!random_walk_layout(num_arms, o, rng, bases)) continue;
    const Team team(model, bases);
    auto checker = make_collision_checker(team, "native");
    const auto single = single_checkers();
    const auto draw = [&](TeamConfiguration& Q) {
      return random_configuration(team, single, o, rng, Q) && !checker->in_collision(Q);
    };
    for (int attempt = 0; attempt < o.attempts_per_layout; ++attempt) {
      if (draw_task(draw)) break;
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
  for (int n = arms_min; n <= arms_max; ++n) check_layout(n, options);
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
