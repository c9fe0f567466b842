#include "armada/learn/sac.hpp"

#include <cmath>

namespace armada {

CriticImpl::CriticImpl(int input, int hidden, const std::vector<int>& widths, bool layer_norm) {
  encoder = SequenceEncoder(input, hidden);
  register_module("lstm", encoder->lstm);
  layers = register_module("layers", torch::nn::ModuleList());
  norms = register_module("norms", torch::nn::ModuleList());
  int in = hidden + 6;
  for (int w : widths) {
    layers->push_back(torch::nn::Linear(in, w));
    if (layer_norm) norms->push_back(torch::nn::LayerNorm(torch::nn::LayerNormOptions({w})));
    in = w;
  }
  out = register_module("out", torch::nn::Linear(in, 1));
}

torch::Tensor CriticImpl::head(const torch::Tensor& encoding, const torch::Tensor& actions) {
  torch::Tensor x = torch::cat({encoding, actions}, 1);
  for (size_t k = 0; k < layers->size(); ++k) {
    x = layers[k]->as<torch::nn::Linear>()->forward(x);
    if (!norms->is_empty()) x = norms[k]->as<torch::nn::LayerNorm>()->forward(x);
    x = torch::tanh(x);
  }
  return out->forward(x).squeeze(1);
}

torch::Tensor CriticImpl::forward(const torch::Tensor& sequences, const torch::Tensor& lengths,
                                  const torch::Tensor& actions) {
  return head(encoder->forward(sequences, lengths), actions);
}

Sac::Sac(const SacOptions& o) : options_(o) {
  torch::manual_seed(static_cast<std::uint64_t>(o.seed));
  actor_ = Actor(107, o.hidden, o.actor_widths);
  q1_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm);
  q2_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm);
  q1_target_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm);
  q2_target_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm);
  torch::NoGradGuard no_grad;
  for (auto [from, to] : {std::pair{q1_, q1_target_}, std::pair{q2_, q2_target_}}) {
    auto src = from->parameters(), dst = to->parameters();
    for (size_t k = 0; k < src.size(); ++k) dst[k].copy_(src[k]);
  }
  actor_opt_ = std::make_unique<torch::optim::Adam>(actor_->parameters(), torch::optim::AdamOptions(o.actor_lr));
  std::vector<torch::Tensor> critic_params = q1_->parameters();
  for (auto& p : q2_->parameters()) critic_params.push_back(p);
  critic_opt_ = std::make_unique<torch::optim::Adam>(critic_params, torch::optim::AdamOptions(o.critic_lr));
}

std::pair<torch::Tensor, torch::Tensor> Sac::split(const torch::Tensor& out) const {
  // Outputs pass a tanh: the mean is in [-1, 1] (the action range) and the variance is the
  // other half mapped onto [min_variance, max_variance].
  torch::Tensor mean = out.slice(1, 0, 6);
  torch::Tensor var = options_.min_variance + (options_.max_variance - options_.min_variance) * 0.5 *
                                                  (out.slice(1, 6, 12) + 1.0);
  return {mean, var};
}

std::pair<torch::Tensor, torch::Tensor> Sac::distribution(const torch::Tensor& obs, const torch::Tensor& lengths) {
  return split(actor_->forward(obs, lengths));
}

namespace {
// Reparametrised sample and its log-probability under N(mean, var) (no squashing).
std::pair<torch::Tensor, torch::Tensor> sample(const torch::Tensor& mean, const torch::Tensor& var) {
  torch::Tensor noise = torch::randn_like(mean);
  torch::Tensor action = mean + var.sqrt() * noise;
  torch::Tensor log_prob = (-0.5 * noise.pow(2) - 0.5 * var.log() - 0.5 * std::log(2 * M_PI)).sum(1);
  return {action, log_prob};
}
}  // namespace

SacStats Sac::update(const torch::Tensor& obs, const torch::Tensor& lengths, const torch::Tensor& actions,
                     const torch::Tensor& rewards, const torch::Tensor& next_obs, const torch::Tensor& next_lengths,
                     const torch::Tensor& terminal) {
  const SacOptions& o = options_;
  SacStats stats;
  // Targets: r + gamma (1 - terminal) (min Q_target(s', a') - alpha log pi(a'|s')).
  torch::Tensor target;
  {
    torch::NoGradGuard no_grad;
    auto [mean, var] = distribution(next_obs, next_lengths);
    auto [next_action, next_log_prob] = sample(mean, var);
    torch::Tensor q_next = torch::min(q1_target_->forward(next_obs, next_lengths, next_action),
                                      q2_target_->forward(next_obs, next_lengths, next_action));
    target = rewards + o.gamma * (1.0 - terminal) * (q_next - o.alpha * next_log_prob);
  }
  // Critics: the encodings are kept for the actor's loss below (detached there).
  torch::Tensor enc1 = q1_->encoder->forward(obs, lengths), enc2 = q2_->encoder->forward(obs, lengths);
  torch::Tensor q1 = q1_->head(enc1, actions), q2 = q2_->head(enc2, actions);
  torch::Tensor critic_loss = torch::mse_loss(q1, target) + torch::mse_loss(q2, target);
  critic_opt_->zero_grad();
  critic_loss.backward();
  critic_opt_->step();
  // Actor: alpha log pi(a|s) - min Q(s, a) with a reparametrised; no gradient through the
  // critics' LSTMs (their encodings are detached) and none into the critics' weights (only the
  // actor's optimiser steps; the critics' gradients are cleared before their next step).
  auto [mean, var] = distribution(obs, lengths);
  auto [action, log_prob] = sample(mean, var);
  torch::Tensor q_new = torch::min(q1_->head(enc1.detach(), action), q2_->head(enc2.detach(), action));
  torch::Tensor actor_loss = (o.alpha * log_prob - q_new).mean();
  actor_opt_->zero_grad();
  actor_loss.backward();
  actor_opt_->step();
  // Polyak averaging of the targets.
  {
    torch::NoGradGuard no_grad;
    for (auto [from, to] : {std::pair{q1_, q1_target_}, std::pair{q2_, q2_target_}}) {
      auto src = from->parameters(), dst = to->parameters();
      for (size_t k = 0; k < src.size(); ++k) dst[k].mul_(1.0 - o.tau).add_(src[k], o.tau);
    }
  }
  ++updates_;
  stats.critic_loss = critic_loss.item<double>();
  stats.actor_loss = actor_loss.item<double>();
  stats.q_mean = q1.mean().item<double>();
  stats.log_prob = log_prob.mean().item<double>();
  return stats;
}

}  // namespace armada
