#include "armada/planning/jacobian_baseline.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "armada/env/observation.hpp"

namespace armada {

namespace {

// The baseline's step for one arm from its own element (its own base frame), written to out.
void baseline_step(const ArmModel& model, ArmData& data, const float* el, const JacobianBaselineOptions& options,
                   double* out) {
  JointVector q;
  for (int k = 0; k < kDof; ++k) q[k] = el[obs::kJoints + k];
  const float* t = el + obs::kTarget;
  const Vec3 target_p(t[0], t[1], t[2]);
  const Mat3 target_R = Eigen::Quaterniond(t[6], t[3], t[4], t[5]).normalized().toRotationMatrix();

  forward_kinematics(model, Transform(), q, data);
  const Transform& ee = data.frames[model.end_effector()];
  Jacobian J = end_effector_jacobian(model, data);
  Eigen::Matrix<double, 6, 1> err;
  err.head<3>() = target_p - ee.t;
  const Eigen::AngleAxisd rot(Mat3(target_R * ee.R.transpose()));
  err.tail<3>() = options.orientation_weight * rot.angle() * rot.axis();
  J.bottomRows<3>() *= options.orientation_weight;

  const Eigen::Matrix<double, 6, 6> JJt =
      J * J.transpose() + options.damping * options.damping * Eigen::Matrix<double, 6, 6>::Identity();
  JointVector step = options.gain * (J.transpose() * JJt.ldlt().solve(err));
  const double largest = step.cwiseAbs().maxCoeff();
  if (largest > options.max_step) step *= options.max_step / largest;
  for (int k = 0; k < kDof; ++k) out[k] = std::isfinite(step[k]) ? step[k] : 0.0;
}

// Arm a's own element: the last of its sequence.
const float* own_element(const float* observations, int a, int seq_capacity, int len) {
  return observations + (static_cast<size_t>(a) * seq_capacity + len - 1) * obs::kElementSize;
}

}  // namespace

void jacobian_baseline_actions(const ArmModel& model, const float* observations, const std::int32_t* lengths,
                               int count, int seq_capacity, const JacobianBaselineOptions& options,
                               double* actions) {
  ArmData data(model);
  for (int a = 0; a < count; ++a) {
    double* out = actions + a * kDof;
    std::fill(out, out + kDof, 0.0);
    const int len = lengths[a];
    if (len <= 0) continue;
    baseline_step(model, data, own_element(observations, a, seq_capacity, len), options, out);
  }
}

int home_near_targets(const ArmModel& model, const float* observations, const std::int32_t* lengths, int count,
                      int seq_capacity, double radius, const JacobianBaselineOptions& options, double* actions) {
  if (!(radius >= 0)) {  // NaN too
    throw std::invalid_argument("expected a homing radius >= 0 m, got " + std::to_string(radius));
  }
  ArmData data(model);
  int homed = 0;
  for (int a = 0; a < count; ++a) {
    const int len = lengths[a];
    if (len <= 0) continue;
    const float* el = own_element(observations, a, seq_capacity, len);
    if (!(obs::target_error(el) < radius)) continue;
    baseline_step(model, data, el, options, actions + a * kDof);
    ++homed;
  }
  return homed;
}

}  // namespace armada
