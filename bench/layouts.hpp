// Random team layouts and configurations shared by the benchmarks.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "armada/collision/collision_checker.hpp"
#include "armada/task/task_sampler.hpp"

namespace armada::bench {

/// Bases by the task sampler's random walk with steps of at most 0.6 m instead of 1 m: tight.
inline std::vector<Pose> tight_layout(int n, std::mt19937_64& rng) {
  TaskSamplerOptions options;
  options.base_step = 0.6;
  std::vector<Pose> poses;
  while (!random_walk_layout(n, options, rng, poses)) {
  }
  return poses;
}

/// Configurations near home (each joint within +-spread rad). With free_only, colliding arms
/// are resampled until the whole team is free (dense layouts rarely are by plain rejection).
inline std::vector<TeamConfiguration> sample_configurations(const Team& team, int count, double spread,
                                                            bool free_only, std::mt19937_64& rng) {
  auto checker = make_collision_checker(team, "native");
  std::uniform_real_distribution<double> u(-spread, spread);
  auto resample = [&](TeamConfiguration& Q, int arm) {
    for (int j = 0; j < kDof; ++j) Q(arm, j) = team.model().home()[j] + u(rng);
  };
  std::vector<TeamConfiguration> out;
  std::vector<char> colliding;
  for (int tries = 0; static_cast<int>(out.size()) < count && tries < 20 * count; ++tries) {
    TeamConfiguration Q(team.size(), kDof);
    for (int i = 0; i < team.size(); ++i) resample(Q, i);
    for (int repair = 0; free_only && repair < 500 && checker->colliding_arms(Q, colliding); ++repair) {
      for (int i = 0; i < team.size(); ++i) {
        if (colliding[i]) resample(Q, i);
      }
    }
    if (!free_only || !checker->in_collision(Q)) out.push_back(Q);
  }
  return out;
}

/// Configurations near home (each joint within +-spread rad) whose exact signed distance is
/// within `band` of contact, on either side.
inline std::vector<TeamConfiguration> sample_near_contact(const Team& team, int count, double spread, double band,
                                                          std::mt19937_64& rng) {
  auto checker = make_collision_checker(team, "native");
  std::uniform_real_distribution<double> u(-spread, spread);
  std::vector<TeamConfiguration> out;
  std::vector<char> colliding;
  for (int tries = 0; static_cast<int>(out.size()) < count && tries < 2000 * count; ++tries) {
    TeamConfiguration Q(team.size(), kDof);
    for (int i = 0; i < team.size(); ++i) {
      for (int j = 0; j < kDof; ++j) Q(i, j) = team.model().home()[j] + u(rng);
    }
    // Arms that collide deeply are resampled a few times, so that larger teams get there too.
    double d = checker->min_distance(Q);
    for (int repair = 0; repair < 50 && d < -band && checker->colliding_arms(Q, colliding); ++repair) {
      for (int i = 0; i < team.size(); ++i) {
        if (colliding[i]) {
          for (int j = 0; j < kDof; ++j) Q(i, j) = team.model().home()[j] + u(rng);
        }
      }
      d = checker->min_distance(Q);
    }
    if (std::abs(d) < band) out.push_back(Q);
  }
  return out;
}

}  // namespace armada::bench
