#include "armada/learn/sac.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace armada {

CriticImpl::CriticImpl(int element, int hidden, const std::vector<int>& widths, bool layer_norm,
                       std::uint32_t features) {
  encoder = SequenceEncoder(element, hidden, features);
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
  const int outputs = PolicyWeights::head_outputs(o.components);  // throws for a bad component count
  if (o.actor_widths.empty() || o.actor_widths.back() != outputs) {
    throw std::invalid_argument("sac: expected the last actor width " + std::to_string(outputs) +
                                (o.components == 1 ? " (6 means, 6 variances)"
                                                   : " (13 per component of the mixture head)"));
  }
  if (!(o.min_variance > 0) || !(o.max_variance >= o.min_variance)) {
    throw std::invalid_argument("sac: expected 0 < min_variance <= max_variance");
  }
  torch::manual_seed(static_cast<std::uint64_t>(o.seed));
  actor_ = Actor(107, o.hidden, o.actor_widths, o.features);
  q1_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm, o.features);
  q2_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm, o.features);
  q1_target_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm, o.features);
  q2_target_ = Critic(107, o.hidden, o.critic_widths, o.critic_layer_norm, o.features);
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
  torch::Tensor out = actor_->forward(obs, lengths);
  if (options_.components == 1) return split(out);
  const MixtureParts m = mixture_parts(out, options_.components, options_.min_variance, options_.max_variance);
  torch::Tensor best = m.log_weight.argmax(1).view({-1, 1, 1}).expand({-1, 1, 6});
  return {m.mean.gather(1, best).squeeze(1), m.var.gather(1, best).squeeze(1)};
}

torch::Tensor Sac::cloning_loss(const torch::Tensor& outputs, const torch::Tensor& actions) const {
  const torch::Tensor target = actions.clamp(-1, 1);
  if (options_.components == 1) return (outputs.slice(1, 0, 6) - target).pow(2).mean(1);
  const MixtureParts m = mixture_parts(outputs, options_.components, options_.min_variance, options_.max_variance);
  return -mixture_log_density(m, target.unsqueeze(1)).squeeze(1);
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

std::pair<torch::Tensor, torch::Tensor> Sac::draw(const torch::Tensor& obs, const torch::Tensor& lengths) {
  torch::Tensor out = actor_->forward(obs, lengths);
  if (options_.components == 1) {
    auto [mean, var] = split(out);
    return sample(mean, var);
  }
  const MixtureParts m = mixture_parts(out, options_.components, options_.min_variance, options_.max_variance);
  torch::Tensor pick;
  {
    torch::NoGradGuard no_grad;
    pick = torch::multinomial(m.log_weight.exp(), 1).view({-1, 1, 1}).expand({-1, 1, 6});
  }
  torch::Tensor mean = m.mean.gather(1, pick).squeeze(1), var = m.var.gather(1, pick).squeeze(1);
  torch::Tensor action = mean + var.sqrt() * torch::randn_like(mean);
  return {action, mixture_log_density(m, action.unsqueeze(1)).squeeze(1)};
}

SacStats Sac::update(const torch::Tensor& obs, const torch::Tensor& lengths, const torch::Tensor& actions,
                     const torch::Tensor& rewards, const torch::Tensor& next_obs, const torch::Tensor& next_lengths,
                     const torch::Tensor& terminal, const torch::Tensor& demonstration, bool update_actor) {
  const SacOptions& o = options_;
  SacStats stats;
  // Targets: r + gamma (1 - terminal) (min Q_target(s', a') - alpha log pi(a'|s')).
  torch::Tensor target;
  {
    torch::NoGradGuard no_grad;
    auto [next_action, next_log_prob] = draw(next_obs, next_lengths);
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
  if (update_actor) {
    torch::Tensor out = actor_->forward(obs, lengths);
    torch::Tensor actor_loss, log_prob, q_scale;
    if (o.components == 1) {
      auto [mean, var] = split(out);
      auto [action, lp] = sample(mean, var);
      torch::Tensor q_new = torch::min(q1_->head(enc1.detach(), action), q2_->head(enc2.detach(), action));
      actor_loss = (o.alpha * lp - q_new).mean();
      log_prob = lp;
      q_scale = q_new.abs().mean().detach();
    } else {
      // Every component's reparametrised action, weighted by the component's probability: the
      // expectation over the mixture, differentiable in the weights as well as the components.
      const int K = o.components;
      const int64_t B = out.size(0);
      const MixtureParts m = mixture_parts(out, K, o.min_variance, o.max_variance);
      torch::Tensor actions_k = m.mean + m.var.sqrt() * torch::randn_like(m.mean);  // (B, K, 6)
      torch::Tensor lp = mixture_log_density(m, actions_k);                           // (B, K)
      torch::Tensor flat = actions_k.reshape({B * K, 6});
      torch::Tensor q_new = torch::min(q1_->head(enc1.detach().repeat_interleave(K, 0), flat),
                                       q2_->head(enc2.detach().repeat_interleave(K, 0), flat))
                                .view({B, K});
      torch::Tensor weight = m.log_weight.exp();
      actor_loss = (weight * (o.alpha * lp - q_new)).sum(1).mean();
      log_prob = (weight * lp).sum(1);
      q_scale = (weight * q_new).sum(1).abs().mean().detach();
    }
    if (o.bc_normalize_q) actor_loss = actor_loss / q_scale.clamp_min(1e-3);
    if (o.bc_weight > 0 && demonstration.defined()) {
      torch::Tensor count = demonstration.sum();
      if (count.item<double>() > 0) {
        torch::Tensor bc = (cloning_loss(out, actions) * demonstration).sum() / count;
        actor_loss = actor_loss + o.bc_weight * bc;
        stats.bc_loss = bc.item<double>();
      }
    }
    actor_opt_->zero_grad();
    actor_loss.backward();
    actor_opt_->step();
    stats.actor_loss = actor_loss.item<double>();
    stats.log_prob = log_prob.mean().item<double>();
  }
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
  stats.q_mean = q1.mean().item<double>();
  return stats;
}

SacStats Sac::update(const SequenceReplayBuffer& buffer, int batch, std::mt19937_64& rng, bool update_actor) {
  if (batch < 1) throw std::invalid_argument("Sac::update: expected batch >= 1");
  if (buffer.size() == 0) throw std::invalid_argument("Sac::update: the replay buffer is empty");
  const int S = buffer.max_length();
  constexpr int E = 107;
  torch::Tensor obs = torch::empty({batch, S, E}), next = torch::empty({batch, S, E});
  torch::Tensor actions = torch::empty({batch, 6}), rewards = torch::empty({batch}), terminal = torch::empty({batch});
  torch::Tensor len = torch::empty({batch}, torch::kInt32), next_len = torch::empty({batch}, torch::kInt32);
  buffer.sample(batch, rng, S, obs.data_ptr<float>(), len.data_ptr<std::int32_t>(), actions.data_ptr<float>(),
                rewards.data_ptr<float>(), next.data_ptr<float>(), next_len.data_ptr<std::int32_t>(),
                terminal.data_ptr<float>());
  return update(obs, len.to(torch::kLong), actions, rewards, next, next_len.to(torch::kLong), terminal, {},
                update_actor);
}

namespace {
Eigen::MatrixXf matrix_of(const torch::Tensor& t) {
  torch::Tensor v = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
  const long rows = v.size(0), cols = v.dim() > 1 ? v.size(1) : 1;
  Eigen::MatrixXf m(rows, cols);
  const float* p = v.data_ptr<float>();
  for (long r = 0; r < rows; ++r) {
    for (long c = 0; c < cols; ++c) m(r, c) = p[r * cols + c];
  }
  return m;
}
}  // namespace

PolicyWeights Sac::policy_weights() const {
  const auto params = actor_->named_parameters();
  auto get = [&](const std::string& name) {
    const torch::Tensor* t = params.find(name);
    if (!t) throw std::logic_error("Sac::policy_weights: the actor has no parameter " + name);
    return matrix_of(*t);
  };
  PolicyWeights w;
  w.weight_ih = get("lstm.weight_ih_l0");
  w.weight_hh = get("lstm.weight_hh_l0");
  w.bias_ih = get("lstm.bias_ih_l0");
  w.bias_hh = get("lstm.bias_hh_l0");
  w.hidden = static_cast<int>(w.weight_hh.cols());
  w.input_size = static_cast<int>(w.weight_ih.cols());
  w.features = actor_->encoder->features;
  w.components = options_.components;
  for (int k = 0; params.find("mlp." + std::to_string(k) + ".weight"); ++k) {
    w.mlp_weights.push_back(get("mlp." + std::to_string(k) + ".weight"));
    w.mlp_biases.push_back(get("mlp." + std::to_string(k) + ".bias"));
  }
  w.validate();
  return w;
}

double Sac::bc_update(const torch::Tensor& obs, const torch::Tensor& lengths, const torch::Tensor& actions) {
  torch::Tensor loss = cloning_loss(actor_->forward(obs, lengths), actions).mean();
  actor_opt_->zero_grad();
  loss.backward();
  actor_opt_->step();
  return loss.item<double>();
}

void Sac::set_actor_learning_rate(double lr) {
  if (!(lr > 0)) throw std::invalid_argument("sac: expected a positive learning rate");
  for (auto& group : actor_opt_->param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
}

namespace {
// The archive entries: every network and optimiser under its name.
template <typename F>
void for_each_part(F&& f, Actor& actor, Critic& q1, Critic& q2, Critic& q1t, Critic& q2t,
                   torch::optim::Adam& actor_opt, torch::optim::Adam& critic_opt) {
  f("actor", *actor);
  f("q1", *q1);
  f("q2", *q2);
  f("q1_target", *q1t);
  f("q2_target", *q2t);
  f("actor_optimizer", actor_opt);
  f("critic_optimizer", critic_opt);
}
}  // namespace

void Sac::save(const std::string& path) const {
  torch::serialize::OutputArchive archive;
  auto* self = const_cast<Sac*>(this);  // serialising reads the modules; the API takes them non-const
  for_each_part(
      [&](const char* name, auto& part) {
        torch::serialize::OutputArchive sub;
        part.save(sub);
        archive.write(name, sub);
      },
      self->actor_, self->q1_, self->q2_, self->q1_target_, self->q2_target_, *self->actor_opt_, *self->critic_opt_);
  archive.write("updates", torch::tensor(static_cast<int64_t>(updates_)));
  const std::string tmp = path + ".tmp";
  archive.save_to(tmp);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error("cannot rename " + tmp + " to " + path);
}

void Sac::load(const std::string& path) {
  // Loaded into a fresh learner first: libtorch's archive reading replaces tensors whatever their
  // shape, so the sizes are compared before this learner takes the result.
  Sac loaded(options_);
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
    for_each_part(
        [&](const char* name, auto& part) {
          torch::serialize::InputArchive sub;
          archive.read(name, sub);
          part.load(sub);
        },
        loaded.actor_, loaded.q1_, loaded.q2_, loaded.q1_target_, loaded.q2_target_, *loaded.actor_opt_,
        *loaded.critic_opt_);
    torch::Tensor updates;
    archive.read("updates", updates);
    loaded.updates_ = updates.item<int64_t>();
  } catch (const c10::Error& e) {
    throw std::invalid_argument("sac: cannot load " + path + ": " + e.what_without_backtrace());
  }
  auto same_sizes = [](torch::nn::Module& a, torch::nn::Module& b) {
    auto pa = a.named_parameters(), pb = b.named_parameters();
    if (pa.size() != pb.size()) return false;
    for (const auto& p : pa) {
      const torch::Tensor* q = pb.find(p.key());
      if (q == nullptr || q->sizes() != p.value().sizes()) return false;
    }
    return true;
  };
  if (!same_sizes(*loaded.actor_, *actor_) || !same_sizes(*loaded.q1_, *q1_) || !same_sizes(*loaded.q2_, *q2_) ||
      !same_sizes(*loaded.q1_target_, *q1_target_) || !same_sizes(*loaded.q2_target_, *q2_target_)) {
    throw std::invalid_argument("sac: cannot load " + path + ": its networks have other sizes than these options give");
  }
  *this = std::move(loaded);
}
}  // namespace armada
