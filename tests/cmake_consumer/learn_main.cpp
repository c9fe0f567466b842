// Trains from C++ with the installed armada::learn, as a C++ user would: fills a replay buffer
// from a BatchedEnv, runs a few SAC updates, saves and reloads the learner, writes its actor as a
// policy file and runs that through the Eigen Policy, which must act as the libtorch actor's mean.
// Usage: armada_learn_consumer [DIR] (where sac.pt and policy.armadapl go). Exits non-zero on a
// wrong answer.
#include <armada/env/batched_env.hpp>
#include <armada/learn/policy.hpp>
#include <armada/learn/replay_buffer.hpp>
#include <armada/learn/sac.hpp>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  using namespace armada;
  const std::string dir = argc > 1 ? argv[1] : ".";
  torch::set_num_threads(1);

  // Rollouts: four envs of 1-2 arm tasks under small random actions.
  BatchedEnvOptions env_options;
  env_options.num_envs = 4;
  BatchedEnv env(EnvConfig{}, std::make_shared<TaskSamplerSource>(1, 2, false), env_options);
  env.reset(3);
  const int E = env.num_envs(), A = env.max_arms(), S = A, slots = E * A;
  const size_t floats = static_cast<size_t>(slots) * S * 107;
  SequenceReplayBuffer buffer(10000, 10000L * 2 * A);
  std::mt19937_64 rng(0);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<float> obs(env.observations(), env.observations() + floats);
  std::vector<std::int32_t> len(env.lengths(), env.lengths() + slots);
  std::vector<double> actions(static_cast<size_t>(slots) * kDof);
  std::vector<std::uint8_t> terminal(slots), finished(E, 0);
  int added = 0;
  for (int step = 0; step < 60; ++step) {
    for (double& a : actions) a = noise(rng);
    env.step(actions.data());
    for (int e = 0; e < E; ++e) {
      for (int k = 0; k < A; ++k) {
        terminal[e * A + k] = env.terminated()[e];
        if (finished[e]) len[e * A + k] = 0;  // NEXT_STEP autoreset: this step started a new episode
      }
      finished[e] = env.terminated()[e] || env.truncated()[e];
    }
    added += buffer.add_batch(obs.data(), len.data(), slots, S, actions.data(), env.rewards(), env.observations(),
                              env.lengths(), terminal.data());
    obs.assign(env.observations(), env.observations() + floats);
    len.assign(env.lengths(), env.lengths() + slots);
  }

  // A small learner: a few updates, saved and reloaded.
  SacOptions options;
  options.hidden = 32;
  options.actor_widths = {32, 12};
  options.critic_widths = {32};
  Sac sac(options);
  SacStats stats;
  for (int k = 0; k < 20; ++k) stats = sac.update(buffer, 64, rng);
  sac.save(dir + "/sac.pt");
  Sac reloaded(options);
  reloaded.load(dir + "/sac.pt");
  save_policy_weights(reloaded.policy_weights(), dir + "/policy.armadapl");
  Policy policy = Policy::load(dir + "/policy.armadapl");

  // The Eigen policy against the libtorch actor's mean on the env's current observations.
  std::vector<float> rows;
  std::vector<std::int32_t> lengths;
  for (int i = 0; i < slots; ++i) {
    if (len[i] < 1) continue;
    rows.insert(rows.end(), obs.begin() + static_cast<long>(i) * S * 107, obs.begin() + static_cast<long>(i + 1) * S * 107);
    lengths.push_back(len[i]);
  }
  const int n = static_cast<int>(lengths.size());
  std::vector<float> out(static_cast<size_t>(n) * policy.output_size());
  policy.forward(rows.data(), lengths.data(), n, S, out.data());
  torch::Tensor mean = reloaded
                           .distribution(torch::from_blob(rows.data(), {n, S, 107}).clone(),
                                         torch::from_blob(lengths.data(), {n}, torch::kInt32).to(torch::kLong))
                           .first;
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 6; ++j) {
      worst = std::max(worst, std::abs(static_cast<double>(out[i * policy.output_size() + j]) -
                                       mean[i][j].item<double>()));
    }
  }
  std::printf("learn: %d transitions, %lld updates (reloaded), critic loss %.4g, q %.4g; Eigen policy vs "
              "libtorch actor on %d arms: max |diff| %.2g\n",
              added, reloaded.updates(), stats.critic_loss, stats.q_mean, n, worst);
  const bool ok = added > 100 && reloaded.updates() == 20 && std::isfinite(stats.critic_loss) && n > 0 &&
                  worst < 1e-4 && policy.weights().hidden == 32;
  return ok ? 0 : 1;
}
