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

// Backends by range(1): native (capsules + exact confirmation, the default), the capsule model
// alone, the exact reference, and the capsule model in FCL and Bullet.
constexpr const char* kBackends[] = {"native", "capsules", "exact", "fcl", "bullet"};
// Configurations by range(2): random (near home, mostly colliding), collision-free, and near
// contact (exact signed distance within 1 cm, either side).
constexpr const char* kConfigurations[] = {"random", "free", "near"};

// A tight layout of `n` arms and 128 of its configurations of kind `mode` (kConfigurations).
struct Workload {
  Team team;
  std::vector<TeamConfiguration> configs;
};
Workload workload(int n, int mode) {
  std::mt19937_64 rng(42 + n);
  Workload w{Team(bench::tight_layout(n, rng)), {}};
  w.configs = mode == 2 ? bench::sample_near_contact(w.team, 128, 1.2, 0.01, rng)
                        : bench::sample_configurations(w.team, 128, mode == 1 ? 0.6 : 3.0, mode == 1, rng);
  return w;
}

// range(0): arms; range(1): backend (kBackends); range(2): configurations (kConfigurations).
void BM_InCollision(benchmark::State& state) {
  const int mode = static_cast<int>(state.range(2));
  const auto [team, configs] = workload(static_cast<int>(state.range(0)), mode);
  if (configs.empty()) {
    state.SkipWithError("no configurations sampled");
    return;
  }
  std::unique_ptr<CollisionChecker> checker;
  try {
    checker = make_collision_checker(team, kBackends[state.range(1)]);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  size_t k = 0, hits = 0;
  for (auto _ : state) {
    hits += checker->in_collision(configs[k++ % configs.size()]);
  }
  state.counters["colliding_fraction"] = static_cast<double>(hits) / static_cast<double>(k);
  // The share of queries that ran an exact polytope test (the native backend's confirmations).
  state.counters["exact_fraction"] = static_cast<double>(checker->exact_queries()) / static_cast<double>(checker->checks());
  state.SetLabel(std::string(kBackends[state.range(1)]) + "/" + kConfigurations[mode]);
}
BENCHMARK(BM_InCollision)
    ->ArgsProduct({{1, 2, 4, 8, 10}, {0, 1, 2, 3, 4}, {0, 1, 2}})
    ->ArgNames({"arms", "backend", "configs"});

// A batch of 128 configurations of one team, native backend: range(1) 0 checks them one by one
// with in_collision (what CollisionChecker.in_collision((B, n, 6)) did before), 1 in one
// in_collision_batch call (8 / n configurations per query for n <= 4 arms); range(2) as above.
// Items: configurations.
void BM_InCollisionBatch(benchmark::State& state) {
  const int mode = static_cast<int>(state.range(2));
  const auto [team, configs] = workload(static_cast<int>(state.range(0)), mode);
  if (configs.empty()) {
    state.SkipWithError("no configurations sampled");
    return;
  }
  std::vector<double> flat;
  for (const auto& q : configs) flat.insert(flat.end(), q.data(), q.data() + q.size());
  auto checker = make_collision_checker(team, "native");
  std::unique_ptr<bool[]> out(new bool[configs.size()]);
  const bool batched = state.range(1) == 1;
  for (auto _ : state) {
    if (batched) {
      checker->in_collision_batch(flat.data(), configs.size(), out.get());
    } else {
      for (size_t b = 0; b < configs.size(); ++b) out[b] = checker->in_collision(configs[b]);
    }
    benchmark::DoNotOptimize(out.get());
  }
  size_t hits = 0;
  for (size_t b = 0; b < configs.size(); ++b) hits += out[b];
  state.counters["colliding_fraction"] = static_cast<double>(hits) / static_cast<double>(configs.size());
  state.SetItemsProcessed(state.iterations() * static_cast<long long>(configs.size()));
  state.SetLabel(std::string(batched ? "batch" : "one by one") + "/" + kConfigurations[mode]);
}
BENCHMARK(BM_InCollisionBatch)->ArgsProduct({{1, 2, 4, 8}, {0, 1}, {0, 1, 2}})->ArgNames({"arms", "batched", "configs"});

}  // namespace

BENCHMARK_MAIN();
