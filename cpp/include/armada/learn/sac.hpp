// Soft Actor-Critic (Haarnoja et al., "Soft Actor-Critic: Off-Policy Maximum Entropy Deep
// Reinforcement Learning with a Stochastic Actor", ICML 2018) for the decentralized policy, in
// libtorch, with the paper's choices (supplementary Table 3): fixed temperature, a Gaussian
// without tanh squashing whose variance lies in [min_variance, max_variance], twin critics with
// Polyak-averaged targets. Built only with ARMADA_WITH_TORCH.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "armada/learn/networks.hpp"
#include "armada/learn/policy.hpp"
#include "armada/learn/replay_buffer.hpp"

namespace armada {

/// A Q network: the sequence encoder, the action concatenated to its final state, an MLP with
/// tanh hidden layers and a linear output (optionally LayerNorm after each hidden layer, as RLPD).
struct CriticImpl : torch::nn::Module {
  /// A critic of `element`-float elements with input features `features`, `hidden` LSTM units
  /// and hidden MLP widths `widths` (output 1).
  CriticImpl(int element, int hidden, const std::vector<int>& widths, bool layer_norm, std::uint32_t features = 0);
  /// Q values (N,) of sequences (N, S, input) with lengths (N,) and actions (N, 6).
  torch::Tensor forward(const torch::Tensor& sequences, const torch::Tensor& lengths, const torch::Tensor& actions);
  /// Q values from encodings already computed (N, hidden).
  torch::Tensor head(const torch::Tensor& encoding, const torch::Tensor& actions);
  /// The encoder.
  SequenceEncoder encoder{nullptr};
  /// Hidden layers, their norms, and the output layer.
  torch::nn::ModuleList layers, norms;
  /// Output layer.
  torch::nn::Linear out{nullptr};
};
TORCH_MODULE(Critic);

/// Options of the SAC learner (defaults: the paper's preset).
struct SacOptions {
  /// LSTM hidden units of the actor and the critics.
  int hidden = 256;
  /// Actor MLP widths (the last is 12: 6 means, 6 variance parameters; 13 components with a
  /// mixture head).
  std::vector<int> actor_widths{128, 64, 12};
  /// Gaussians in the actor's head (learn/policy.hpp): 1, the paper's; K > 1, a mixture. A
  /// mixture actor's targets draw a component and sample it; its loss is the expectation over
  /// components of alpha log pi(a_k) - Q(s, a_k), each a_k reparametrised within its component,
  /// so that the gradient reaches the mixture weights too; its cloning terms are the
  /// demonstrated actions' negative log-likelihood.
  int components = 1;
  /// Critic hidden MLP widths (the output layer of 1 is added).
  std::vector<int> critic_widths{128, 64};
  /// LayerNorm after each critic hidden layer (RLPD).
  bool critic_layer_norm = false;
  /// Adam learning rate of the actor.
  double actor_lr = 5e-4;
  /// Adam learning rate of the critics.
  double critic_lr = 1e-3;
  /// Discount factor.
  double gamma = 0.99;
  /// Polyak factor of the target critics.
  double tau = 0.001;
  /// Fixed entropy temperature.
  double alpha = 0.001;
  /// Variance range of the Gaussian policy.
  double min_variance = 1e-8;
  /// See min_variance.
  double max_variance = 0.1;
  /// Weight of a behaviour-cloning term in the actor's loss: the mean-squared distance between the
  /// action mean and the batch's action on the transitions marked as demonstrations (0: off).
  double bc_weight = 0;
  /// Divides the actor's SAC terms (alpha log pi - Q) by the batch's mean |Q| (not
  /// differentiated; at least 1e-3), as TD3+BC does (Fujimoto & Gu, NeurIPS 2021): the
  /// behaviour-cloning term then keeps its pull as the critics' values grow.
  bool bc_normalize_q = false;
  /// Input feature bits of the actor and the critics (learn/features.hpp; 0: the paper's raw
  /// element).
  std::uint32_t features = 0;
  /// Seed of the initialisation and of the policy noise.
  std::uint64_t seed = 0;
};

/// Statistics of one update.
struct SacStats {
  /// Critic loss (sum of both critics' mean-squared TD errors).
  double critic_loss = 0;
  /// Actor loss.
  double actor_loss = 0;
  /// Mean Q of the batch's actions.
  double q_mean = 0;
  /// Mean log-probability of the actor's sampled actions.
  double log_prob = 0;
  /// Behaviour-cloning loss of the demonstration transitions (0 when there are none or bc_weight is 0).
  double bc_loss = 0;
};

/// The learner: actor, twin critics, target critics and their optimisers.
class Sac {
 public:
  /// A learner with freshly initialised networks.
  explicit Sac(const SacOptions& options);
  /// One SAC update on a batch: sequences (B, S, 107), lengths (B,), actions (B, 6), rewards (B,),
  /// next sequences and lengths, terminal flags (B,) in {0, 1}, and optionally demonstration flags
  /// (B,) in {0, 1} for the bc_weight term. The actor's loss reaches the critics only through their
  /// heads: the critics' encodings of the batch are computed once and detached for it. With
  /// `update_actor` false only the critics (and their targets) learn, as when the critics catch up
  /// with a warm-started actor.
  SacStats update(const torch::Tensor& obs, const torch::Tensor& lengths, const torch::Tensor& actions,
                  const torch::Tensor& rewards, const torch::Tensor& next_obs, const torch::Tensor& next_lengths,
                  const torch::Tensor& terminal, const torch::Tensor& demonstration = {}, bool update_actor = true);
  /// One update on `batch` transitions sampled uniformly from `buffer` with `rng` (all of them
  /// treated as the agent's own, none as demonstrations). Throws std::invalid_argument when the
  /// buffer is empty or batch < 1.
  SacStats update(const SequenceReplayBuffer& buffer, int batch, std::mt19937_64& rng, bool update_actor = true);
  /// One behaviour-cloning step of the actor (its own optimiser): mean-squared error between the
  /// action mean and `actions` (B, 6), clipped to [-1, 1] (a mixture actor: their negative
  /// log-likelihood). Returns the loss.
  double bc_update(const torch::Tensor& obs, const torch::Tensor& lengths, const torch::Tensor& actions);
  /// Sets the learning rate of the actor's optimiser (as between a warm start and SAC).
  void set_actor_learning_rate(double lr);
  /// Writes the networks, target networks, optimiser states and the update count to `path`
  /// (a libtorch archive), atomically.
  void save(const std::string& path) const;
  /// Restores what save() wrote. Throws std::invalid_argument when the file is missing or its
  /// networks do not have this learner's sizes.
  void load(const std::string& path);
  /// Action mean (N, 6) and variance (N, 6) of the actor for sequences (a mixture actor: those
  /// of each row's likeliest component).
  std::pair<torch::Tensor, torch::Tensor> distribution(const torch::Tensor& obs, const torch::Tensor& lengths);
  /// The actor (named like armada.Policy's arrays).
  Actor& actor() { return actor_; }
  /// The actor's weights for the Eigen forward pass: `Policy(sac.policy_weights())` acts as
  /// the actor's mean does, and save_policy_weights() writes the file armada.Policy.load reads.
  PolicyWeights policy_weights() const;
  /// The options.
  const SacOptions& options() const { return options_; }
  /// Updates made.
  long long updates() const { return updates_; }

 private:
  std::pair<torch::Tensor, torch::Tensor> split(const torch::Tensor& out) const;
  // Reparametrised actions (B, 6) drawn from the actor's distribution for sequences, with their
  // log-probabilities (B,); for a mixture, the component is drawn first (no gradient).
  std::pair<torch::Tensor, torch::Tensor> draw(const torch::Tensor& obs, const torch::Tensor& lengths);
  // The cloning loss per row (B,): squared error of the mean, or the mixture's negative log-likelihood.
  torch::Tensor cloning_loss(const torch::Tensor& outputs, const torch::Tensor& actions) const;
  SacOptions options_;
  Actor actor_{nullptr};
  Critic q1_{nullptr}, q2_{nullptr}, q1_target_{nullptr}, q2_target_{nullptr};
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_;
  long long updates_ = 0;
};

}  // namespace armada
