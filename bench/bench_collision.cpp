// Google Benchmark: forward kinematics per arm and composite collision checks for teams of
// 1-10 arms in random tight layouts, native against FCL and Bullet on the same capsules.
#include <benchmark/benchmark.h>

#include "collision/team_kinematics.hpp"
#include "layouts.hpp"

namespace {

using namespace armada;

void BM_ForwardKinematics(benchmark::State& state) {
  const ArmModel& model = ArmModel::ur5();
  ArmData data(model);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-3, 3);
  std::vector<JointVector> qs(256);
  for (auto& q : qs) q = JointVector::NullaryExpr([&](Eigen::Index) { return u(rng); });
  size_t k = 0;
  for (auto _ : state) {
    forward_kinematics(model, Transform::identity(), qs[k++ & 255], data);
    benchmark::DoNotOptimize(data.frames.back().t);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ForwardKinematics);

// Kinematics and capsule end points of a whole team at once, vectorized across arms (the
// native checker's first step); range(0): arms. Eight arms fill one block.
void BM_TeamKinematics(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::mt19937_64 rng(7 + n);
  const Team team(bench::tight_layout(n, rng));
  detail::TeamKinematics kin(team);
  std::vector<double, Eigen::aligned_allocator<double>> capsules(kin.capsule_doubles());
  const auto configs = bench::sample_configurations(team, 64, 3.0, false, rng);
  size_t k = 0;
  for (auto _ : state) {
    kin.compute(configs[k++ % configs.size()], capsules.data());
    benchmark::DoNotOptimize(capsules.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_TeamKinematics)->Arg(1)->Arg(8)->ArgName("arms");

// range(0): arms; range(1): 0 native, 1 fcl, 2 bullet; range(2): 1 collision-free configs only.
void BM_InCollision(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const char* names[] = {"native", "fcl", "bullet"};
  std::mt19937_64 rng(42 + n);
  const Team team(bench::tight_layout(n, rng));
  const bool free_only = state.range(2) != 0;
  const auto configs = bench::sample_configurations(team, 128, free_only ? 0.6 : 3.0, free_only, rng);
  if (configs.empty()) {
    state.SkipWithError("no configurations sampled");
    return;
  }
  std::unique_ptr<CollisionChecker> checker;
  try {
    checker = make_collision_checker(team, names[state.range(1)]);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  size_t k = 0, hits = 0;
  for (auto _ : state) {
    hits += checker->in_collision(configs[k++ % configs.size()]);
  }
  state.counters["colliding_fraction"] = static_cast<double>(hits) / static_cast<double>(k);
  state.SetLabel(std::string(names[state.range(1)]) + (free_only ? "/free" : "/random"));
}
BENCHMARK(BM_InCollision)
    ->ArgsProduct({{1, 2, 4, 8, 10}, {0, 1, 2}, {0, 1}})
    ->ArgNames({"arms", "backend", "free"});

}  // namespace

BENCHMARK_MAIN();
