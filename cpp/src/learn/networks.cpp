#include "armada/learn/networks.hpp"

#include "armada/learn/features.hpp"
#include "armada/learn/policy.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace armada {

torch::Tensor with_features(const torch::Tensor& sequences, std::uint32_t flags) {
  if (flags == 0) return sequences;
  TORCH_CHECK(sequences.dim() == 3 && sequences.scalar_type() == torch::kFloat32, "expected float sequences (N, S, E)");
  torch::Tensor in = sequences.contiguous();
  const int64_t N = in.size(0), S = in.size(1), E = in.size(2);
  torch::Tensor out = torch::empty({N, S, E + features::extra_size(flags)}, torch::kFloat32);
  features::augment(in.data_ptr<float>(), N * S, static_cast<int>(E), flags, out.data_ptr<float>());
  return out;
}

SequenceEncoderImpl::SequenceEncoderImpl(int element, int hidden, std::uint32_t feature_bits) : features(feature_bits) {
  const int input = element + features::extra_size(feature_bits);
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(input, hidden).num_layers(1).batch_first(true)));
}

torch::Tensor SequenceEncoderImpl::forward(const torch::Tensor& raw, const torch::Tensor& lengths) {
  const torch::Tensor sequences = with_features(raw, features);
  // Sequences are zero-padded at the end, so the output at step length - 1 is exactly the final
  // state of the unpadded sequence: run the padded batch and gather it there (libtorch 1.13's
  // packed-sequence LSTM is several times slower on CPU than the padded one).
  torch::Tensor out = std::get<0>(lstm->forward(sequences));  // (N, S, hidden)
  torch::Tensor last = (lengths.to(torch::kInt64) - 1).clamp_min(0).view({-1, 1, 1}).expand({-1, 1, out.size(2)});
  return out.gather(1, last).squeeze(1);
}

ActorImpl::ActorImpl(int element, int hidden, const std::vector<int>& widths, std::uint32_t features) {
  // Registered under "lstm" directly (not "encoder.lstm") so parameter names match the policy
  // file's.
  encoder = SequenceEncoder(element, hidden, features);
  register_module("lstm", encoder->lstm);
  mlp = register_module("mlp", torch::nn::ModuleList());
  int in = hidden;
  for (int w : widths) {
    mlp->push_back(torch::nn::Linear(in, w));
    in = w;
  }
}

torch::Tensor ActorImpl::forward(const torch::Tensor& sequences, const torch::Tensor& lengths) {
  torch::Tensor x = encoder->forward(sequences, lengths);
  for (const auto& layer : *mlp) x = torch::tanh(layer->as<torch::nn::Linear>()->forward(x));
  return x;
}

MixtureParts mixture_parts(const torch::Tensor& outputs, int components, double min_variance, double max_variance) {
  const int K = components;
  if (K < 1 || K > kMaxComponents) {
    throw std::invalid_argument("mixture: expected 1 to " + std::to_string(kMaxComponents) + " components");
  }
  if (!(min_variance > 0) || !(max_variance >= min_variance)) {
    throw std::invalid_argument("mixture: expected 0 < min_variance <= max_variance");
  }
  if (outputs.dim() != 2 || outputs.size(1) != 13 * K) {
    throw std::invalid_argument("mixture: expected outputs (N, " + std::to_string(13 * K) + ")");
  }
  const int64_t N = outputs.size(0);
  MixtureParts m;
  m.mean = outputs.slice(1, 0, 6 * K).reshape({N, K, 6});
  m.var = min_variance + (max_variance - min_variance) * 0.5 * (outputs.slice(1, 6 * K, 12 * K).reshape({N, K, 6}) + 1.0);
  m.log_weight = torch::log_softmax(kMixtureLogitScale * outputs.slice(1, 12 * K, 13 * K), 1);
  return m;
}

torch::Tensor mixture_log_density(const MixtureParts& m, const torch::Tensor& actions) {
  // (N, M, 1, 6) against (N, 1, K, 6): every action under every component.
  torch::Tensor diff = actions.unsqueeze(2) - m.mean.unsqueeze(1);
  torch::Tensor var = m.var.unsqueeze(1);
  torch::Tensor log_density = (-0.5 * (diff.pow(2) / var + var.log() + std::log(2 * M_PI))).sum(3);  // (N, M, K)
  return torch::logsumexp(log_density + m.log_weight.unsqueeze(1), 2);
}

torch::Tensor mixture_nll(const torch::Tensor& outputs, const torch::Tensor& actions, int components,
                          double min_variance, double max_variance) {
  if (actions.dim() != 2 || actions.size(1) != 6 || outputs.dim() != 2 || actions.size(0) != outputs.size(0)) {
    throw std::invalid_argument("mixture_nll: expected outputs (N, " + std::to_string(13 * components) +
                                ") and actions (N, 6)");
  }
  const MixtureParts m = mixture_parts(outputs, components, min_variance, max_variance);
  return -mixture_log_density(m, actions.unsqueeze(1)).mean();
}

}  // namespace armada
