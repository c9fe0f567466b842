#include "armada/planning/expert.hpp"

#include <atomic>
#include <memory>

#include "armada/env/thread_pool.hpp"

namespace armada {

namespace {

void execute(const EnvModel& model, const Task& task, ExpertDemo& demo) {
  EnvData data;
  env_reset(model, data, task);
  const int dof = demo.num_arms * kDof;
  const int steps = static_cast<int>(demo.actions.size() / dof);
  StepOutcome out;
  for (int k = 0; k < steps && !data.done; ++k) out = env_step(model, data, demo.actions.data() + k * dof);
  demo.executed = true;
  demo.reached = out.success;
  demo.collided = out.collided;
  demo.steps = data.steps;
}

}  // namespace

std::vector<ExpertDemo> plan_experts(const TaskSource& tasks, const std::vector<std::uint64_t>& keys,
                                     const EnvConfig& env_config, const ExpertOptions& options, int threads) {
  const EnvModel model(env_config);
  const bool clear = options.birrt.clearance > 0;
  std::vector<ExpertDemo> demos(keys.size());
  ThreadPool pool(threads);
  std::atomic<size_t> next{0};
  // One range per thread; each takes the next task as it finishes one (planning times vary by
  // orders of magnitude).
  pool.parallel_for(pool.size(), [&](int, int) {
    Task task;
    for (size_t i; (i = next++) < keys.size();) {
      ExpertDemo& demo = demos[i];
      demo.task_key = keys[i];
      tasks.get(keys[i], task);
      demo.num_arms = static_cast<int>(task.base_poses.size());
      const Team team(*model.arm, task.base_poses);
      BiRRTOptions birrt = options.birrt;
      birrt.seed = task_seed(options.birrt.seed, keys[i]);
      // One planner, and with it one native checker, per task: decimation queries the planner's
      // own checker. Only the rare paths build more: a planner without clearance when a
      // clearance plan fails (and an exact checker for its decimation), and the retry's planner.
      std::unique_ptr<BiRRT> planner = make_birrt(team, birrt, options.backend);
      std::unique_ptr<CollisionChecker> exact;
      auto attempt = [&](const BiRRTOptions& o) {
        if (planner->options().resolution != o.resolution) planner = make_birrt(team, o, options.backend);
        demo.plan = planner->plan(task.start, task.goal);
        demo.cleared = clear && demo.plan.success;
        CollisionChecker* checker = &planner->checker();
        if (clear) {
          if (!exact) exact = make_collision_checker(team, "native");
          checker = exact.get();
        }
        if (clear && !demo.plan.success) {
          const long long checks = demo.plan.collision_checks;
          const double seconds = demo.plan.seconds;
          BiRRTOptions unclear = o;
          unclear.clearance = 0;
          demo.plan = make_birrt(team, unclear, options.backend)->plan(task.start, task.goal);
          demo.plan.collision_checks += checks;
          demo.plan.seconds += seconds;
        }
        demo.waypoints.clear();
        demo.actions.clear();
        if (!demo.plan.success) return;
        const int dof = demo.num_arms * kDof;
        demo.waypoints = decimate_path(demo.plan.path, dof, options.actions.angle_tolerance, checker, o.resolution);
        ExpertActionOptions follow = options.actions;
        follow.angle_tolerance = 0;  // the waypoints are decimated already: follow them as they are
        demo.actions = path_to_actions(model, demo.waypoints, demo.num_arms, follow);
        if (options.execute) execute(model, task, demo);
      };
      attempt(birrt);
      if (demo.executed && demo.collided && options.retry_resolution > 0 &&
          options.retry_resolution < birrt.resolution) {
        const long long checks = demo.plan.collision_checks;
        const double seconds = demo.plan.seconds;
        birrt.resolution = options.retry_resolution;
        attempt(birrt);
        demo.retried = true;
        demo.plan.collision_checks += checks;
        demo.plan.seconds += seconds;
      }
    }
  });
  return demos;
}

}  // namespace armada
