#include "armada/planning/expert_actions.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace armada {

std::vector<double> decimate_path(const std::vector<double>& path, int dof, double angle_tolerance,
                                  CollisionChecker* checker, double resolution) {
  if (dof <= 0 || path.size() % dof != 0 || path.empty()) {
    throw std::invalid_argument("decimate_path: expected a non-empty path of whole waypoints");
  }
  const int n = static_cast<int>(path.size() / dof);
  auto at = [&](int k) { return path.data() + static_cast<size_t>(k) * dof; };
  std::vector<double> out(at(0), at(0) + dof);
  int last = 0;  // index of the last kept waypoint
  TeamConfiguration qa, qb;
  if (checker) {
    qa.resize(dof / kDof, kDof);
    qb.resize(dof / kDof, kDof);
  }
  // Whether the edge last -> k + 1 that dropping k creates is collision-free.
  auto merged_edge_free = [&](int k) {
    if (!checker) return true;
    std::copy(at(last), at(last) + dof, qa.data());
    std::copy(at(k + 1), at(k + 1) + dof, qb.data());
    return !checker->motion_in_collision(qa, qb, resolution, false);
  };
  for (int k = 1; k < n; ++k) {
    // Skip repeats of the last kept waypoint.
    double step2 = 0;
    for (int j = 0; j < dof; ++j) step2 += (at(k)[j] - at(last)[j]) * (at(k)[j] - at(last)[j]);
    if (step2 == 0 && k < n - 1) continue;
    if (k == n - 1) {
      if (step2 > 0 || n == 1) out.insert(out.end(), at(k), at(k) + dof);
      else if (out.size() == static_cast<size_t>(dof)) out.insert(out.end(), at(k), at(k) + dof);
      break;
    }
    // Keep k when the direction last -> k differs from k -> k+1 by at least the tolerance.
    double dot = 0, a2 = 0, b2 = 0;
    for (int j = 0; j < dof; ++j) {
      const double a = at(k)[j] - at(last)[j], b = at(k + 1)[j] - at(k)[j];
      dot += a * b;
      a2 += a * a;
      b2 += b * b;
    }
    if (b2 == 0) continue;
    const double angle = std::acos(std::clamp(dot / std::sqrt(a2 * b2), -1.0, 1.0));
    if (angle >= angle_tolerance || !merged_edge_free(k)) {
      out.insert(out.end(), at(k), at(k) + dof);
      last = k;
    }
  }
  return out;
}

std::vector<double> path_to_actions(const EnvModel& model, const std::vector<double>& path, int num_arms,
                                    const ExpertActionOptions& options) {
  const int dof = num_arms * kDof;
  if (num_arms < 1 || path.size() % dof != 0 || path.empty()) {
    throw std::invalid_argument("path_to_actions: expected a path of waypoints x " + std::to_string(num_arms) +
                                " x 6 values");
  }
  const EnvConfig& c = model.config;
  if (!(options.max_step > 0) || options.max_step > c.action_limit) {
    throw std::invalid_argument("path_to_actions: expected 0 < max_step <= the action limit");
  }
  for (int k = 0; k < kDof; ++k) {
    if (c.kp * options.max_step > model.arm->velocity_limits()[k] * c.substep_dt) {
      throw std::invalid_argument("path_to_actions: max_step " + std::to_string(options.max_step) +
                                  " would hit the velocity limit of joint " + std::to_string(k) +
                                  ", so the joints would leave the planned edges");
    }
  }
  // The fraction of an action covered by one step when no joint is velocity-limited.
  const double f = 1.0 - std::pow(1.0 - c.kp, c.substeps);
  const std::vector<double> way = decimate_path(path, dof, options.angle_tolerance);
  const int n = static_cast<int>(way.size() / dof);
  TeamConfiguration q = Eigen::Map<const TeamConfiguration>(way.data(), num_arms, kDof);
  TeamConfiguration target(num_arms, kDof), action(num_arms, kDof);
  std::vector<double> actions;
  // Snap to a waypoint once within this max-norm distance (float rounding of the dynamics).
  constexpr double kArrived = 1e-9;
  for (int w = 1; w < n; ++w) {
    const Eigen::Map<const TeamConfiguration> goal(way.data() + static_cast<size_t>(w) * dof, num_arms, kDof);
    for (int guard = 0; guard < 100000; ++guard) {
      const TeamConfiguration rest = goal - q;
      const double m = rest.cwiseAbs().maxCoeff();
      if (m <= kArrived) break;
      action = m / f <= options.max_step ? TeamConfiguration(rest / f) : TeamConfiguration(rest * (options.max_step / m));
      actions.insert(actions.end(), action.data(), action.data() + dof);
      target = q + action;
      for (int s = 0; s < c.substeps; ++s) joint_substep(model, q, target);
    }
  }
  return actions;
}

}  // namespace armada
