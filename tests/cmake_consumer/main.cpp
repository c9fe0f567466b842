// Uses the installed library: FK of the UR5, a two-arm collision check, and a batched env
// episode. Exits non-zero on a wrong answer.
#include <armada/collision/collision_checker.hpp>
#include <armada/env/batched_env.hpp>

#include <cmath>
#include <cstdio>
#include <memory>

int main() {
  using namespace armada;
  const ArmModel& ur5 = ArmModel::ur5();
  const Pose ee = end_effector_pose(ur5, Transform::identity(), JointVector::Zero());
  Pose a, b;
  a << 0, 0, 0, 0, 0, 0, 1;
  b << 0.05, 0, 0, 0, 0, 0, 1;
  auto checker = make_collision_checker(Team({a, b}));
  TeamConfiguration Q(2, kDof);
  Q.row(0) = Q.row(1) = ur5.home().transpose();
  const bool hit = checker->in_collision(Q);
  std::printf("ee at q=0: (%.5f, %.5f, %.5f); overlapping arms collide: %s\n", ee[0], ee[1], ee[2],
              hit ? "yes" : "no");

  // Two envs of sampled 2-arm tasks, stepped with zero actions until one episode ends.
  BatchedEnvOptions options;
  options.num_envs = 2;
  BatchedEnv env(EnvConfig{}, std::make_shared<TaskSamplerSource>(2, 2, false), options);
  env.reset(7);
  std::vector<double> zero(options.num_envs * env.max_arms() * kDof, 0.0);
  int steps = 0;
  while (!env.terminated()[0] && !env.truncated()[0] && steps < 1000) {
    env.step(zero.data());
    ++steps;
  }
  std::printf("env 0: episode of %d steps, truncated %d, observation length %d\n", steps, env.truncated()[0],
              env.lengths()[0]);
  const bool ok = std::abs(ee[0] - 0.81725) < 1e-9 && hit && env.truncated()[0] && steps == 500 &&
                  env.lengths()[0] >= 1;
  return ok ? 0 : 1;
}
