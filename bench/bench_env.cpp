// Env throughput: arm-steps per second of the batched env (12 substeps with collision and reach
// checks per step, plus every arm's observation), by team size and thread count.
//
// Two action regimes: "small" random joint steps U(-0.1, 0.1) rad (episodes run long: the cost
// of stepping) and "large" U(-1, 1) rad (frequent collisions: autoresets included).
#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <vector>

#include "armada/env/batched_env.hpp"
#include "armada/planning/expert.hpp"

using namespace armada;

namespace {

std::shared_ptr<TaskList> tasks_for(int arms) {
  static std::vector<std::shared_ptr<TaskList>> cache(16);
  if (!cache[arms]) cache[arms] = std::make_shared<TaskList>(sample_tasks(ArmModel::ur5(), 0, 64, arms, arms, false, 2026, 2));
  return cache[arms];
}

void BM_EnvStep(benchmark::State& state) {
  const int arms = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const double scale = state.range(2) ? 1.0 : 0.1;
  BatchedEnvOptions o;
  o.num_envs = 16;
  o.threads = threads;
  BatchedEnv env(EnvConfig{}, tasks_for(arms), o);
  env.reset(1);
  // A fixed bank of random actions, cycled, so the timed loop does no random draws.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-scale, scale);
  const size_t per_step = static_cast<size_t>(o.num_envs) * env.max_arms() * kDof;
  std::vector<double> bank(per_step * 64);
  for (auto& a : bank) a = u(rng);
  size_t k = 0;
  long long arm_steps = 0, resets = 0;
  for (auto _ : state) {
    env.step(bank.data() + per_step * (k++ % 64));
    for (int e = 0; e < o.num_envs; ++e) {
      arm_steps += env.num_arms()[e];
      resets += env.episode_steps()[e] == 0;
    }
  }
  state.counters["arm_steps_per_s"] = benchmark::Counter(static_cast<double>(arm_steps), benchmark::Counter::kIsRate);
  state.counters["reset_fraction"] = static_cast<double>(resets) / (static_cast<double>(state.iterations()) * o.num_envs);
}

// The expert's batch job: plan_experts on 64 tasks of range(0) arms, one thread, shortcut
// paths, executed through the env (the demonstrations of training). Items: tasks.
void BM_PlanExperts(benchmark::State& state) {
  const int arms = static_cast<int>(state.range(0));
  const auto tasks = tasks_for(arms);
  std::vector<std::uint64_t> keys(static_cast<size_t>(tasks->size()));
  for (size_t i = 0; i < keys.size(); ++i) keys[i] = i;
  ExpertOptions o;
  o.birrt.shortcut = true;
  long long solved = 0;
  for (auto _ : state) {
    for (const ExpertDemo& d : plan_experts(*tasks, keys, EnvConfig{}, o, 1)) solved += d.plan.success;
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long long>(keys.size()));
  state.counters["solved_fraction"] = static_cast<double>(solved) / (static_cast<double>(state.iterations()) * keys.size());
}

}  // namespace

BENCHMARK(BM_PlanExperts)->ArgName("arms")->Arg(1)->Arg(2)->Arg(4)->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK(BM_EnvStep)
    ->ArgNames({"arms", "threads", "large"})
    ->ArgsProduct({{1, 4, 8, 10}, {1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
