#include "armada/learn/networks.hpp"

#include "armada/learn/features.hpp"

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

}  // namespace armada
