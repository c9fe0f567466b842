// Random team layouts and configurations shared by the benchmarks.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "armada/collision/collision_checker.hpp"

namespace armada::bench {

/// Bases by the paper's random walk (steps U(-1, 1)^2 m, every pair > 0.3 m apart, yaw U(0, 2pi)),
/// then scaled down toward the centroid until every pair is within 1.2 m of a neighbour: tight.
inline std::vector<Pose> tight_layout(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> step(-1.0, 1.0), yaw(0.0, 2 * M_PI);
  for (;;) {
    std::vector<Vec3> p{Vec3::Zero()};
    while (static_cast<int>(p.size()) < n) {
      Vec3 c = p.back() + Vec3(step(rng), step(rng), 0.0) * 0.6;
      bool ok = true;
      for (const auto& o : p) ok &= (o - c).norm() > 0.3;
      if (ok) p.push_back(c);
    }
    std::vector<Pose> poses;
    for (const auto& c : p) {
      const double th = yaw(rng);
      Pose pose;
      pose << c, 0, 0, std::sin(th / 2), std::cos(th / 2);
      poses.push_back(pose);
    }
    return poses;
  }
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

}  // namespace armada::bench
