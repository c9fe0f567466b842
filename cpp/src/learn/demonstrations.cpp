#include "armada/learn/demonstrations.hpp"

#include <algorithm>

namespace armada {

StepOutcome record_demonstration(const EnvModel& model, const Task& task, const std::vector<double>& actions,
                                 SequenceReplayBuffer& buffer) {
  EnvData data;
  env_reset(model, data, task);
  const int n = data.num_arms, dof = n * kDof;
  std::vector<float> obs(static_cast<size_t>(n) * n * obs::kElementSize), next(obs.size());
  std::vector<std::int32_t> len(n), next_len(n);
  std::vector<double> rewards(n);
  std::vector<std::uint8_t> terminal(n);
  env_observe(model, data, obs.data(), n, len.data());
  StepOutcome out;
  const int steps = static_cast<int>(actions.size() / dof);
  for (int k = 0; k < steps && !data.done; ++k) {
    // The clipped action is what the env applies, so that is what is stored.
    std::vector<double> applied(actions.begin() + static_cast<long>(k) * dof, actions.begin() + static_cast<long>(k + 1) * dof);
    for (double& a : applied) a = std::clamp(a, -model.config.action_limit, model.config.action_limit);
    out = env_step(model, data, applied.data());
    env_observe(model, data, next.data(), n, next_len.data());
    for (int i = 0; i < n; ++i) {
      rewards[i] = data.reward[i];
      terminal[i] = out.terminated;
    }
    buffer.add_batch(obs.data(), len.data(), n, n, applied.data(), rewards.data(), next.data(), next_len.data(),
                     terminal.data());
    std::swap(obs, next);
    std::swap(len, next_len);
  }
  return out;
}

}  // namespace armada
