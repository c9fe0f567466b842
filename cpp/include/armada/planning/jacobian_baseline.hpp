// A planner that needs no learning: every arm steps toward its own target along its
// Jacobian (damped least squares), ignoring the other arms.
#pragma once

#include <cstdint>

#include "armada/robot/arm_model.hpp"

namespace armada {

/// Options of the Jacobian baseline.
struct JacobianBaselineOptions {
  /// Multiplies the least-squares joint step. The env's position control covers about a fifth
  /// of an action per step (1 - (1 - kp)^12 = 0.215), so about 4 closes most of the error.
  double gain = 4.0;
  /// Damping of the least-squares solve (avoids huge steps near singularities).
  double damping = 0.2;
  /// Largest joint step of an action (rad); the step is scaled down uniformly to fit.
  double max_step = 1.0;
  /// Weight of the orientation error (rad) against the position error (m).
  double orientation_weight = 0.5;
};

/// Actions (count x 6, row-major) for `count` arms from their observations, laid out as the
/// env writes them (arm a's sequence at observations[a * seq_capacity * 107], its own element
/// last, lengths[a] elements; see env/observation.hpp). Each arm uses only its own joints,
/// end effector and target, so it ignores its neighbours. Arms with length 0 get zero actions.
void jacobian_baseline_actions(const ArmModel& model, const float* observations, const std::int32_t* lengths,
                               int count, int seq_capacity, const JacobianBaselineOptions& options,
                               double* actions);

/// Homing: the actions (count x 6, row-major, in place) of the arms whose end effector is less
/// than `radius` (m) from its target become the baseline's step toward it; the others (any
/// planner's) are kept. Near its target an arm's way is short and its own damped least-squares
/// step lands on the target where a learned policy may wander round it. Returns the number of
/// arms homed; std::invalid_argument for a radius < 0 or NaN (0 homes none; infinity, all).
int home_near_targets(const ArmModel& model, const float* observations, const std::int32_t* lengths, int count,
                      int seq_capacity, double radius, const JacobianBaselineOptions& options, double* actions);

}  // namespace armada
