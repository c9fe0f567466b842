#include "armada/planning/jacobian_baseline.hpp"

#include <algorithm>
#include <cmath>

#include "armada/env/observation.hpp"

namespace armada {

void jacobian_baseline_actions(const ArmModel& model, const float* observations, const std::int32_t* lengths,
                               int count, int seq_capacity, const JacobianBaselineOptions& options,
                               double* actions) {
  ArmData data(model);
  const Transform identity;
  for (int a = 0; a < count; ++a) {
    double* out = actions + a * kDof;
    std::fill(out, out + kDof, 0.0);
    const int len = lengths[a];
    if (len <= 0) continue;
    // The arm's own element is the last of its sequence, in its own base frame.
    const float* el = observations + (static_cast<size_t>(a) * seq_capacity + len - 1) * obs::kElementSize;
    JointVector q;
    for (int k = 0; k < kDof; ++k) q[k] = el[obs::kJoints + k];
    const float* t = el + obs::kTarget;
    const Vec3 target_p(t[0], t[1], t[2]);
    const Mat3 target_R = Eigen::Quaterniond(t[6], t[3], t[4], t[5]).normalized().toRotationMatrix();

    forward_kinematics(model, identity, q, data);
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
}

}  // namespace armada
