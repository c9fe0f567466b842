#include "armada/learn/networks.hpp"

namespace armada {

SequenceEncoderImpl::SequenceEncoderImpl(int input, int hidden) {
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(input, hidden).num_layers(1).batch_first(true)));
}

torch::Tensor SequenceEncoderImpl::forward(const torch::Tensor& sequences, const torch::Tensor& lengths) {
  // Sequences are zero-padded at the end, so the output at step length - 1 is exactly the final
  // state of the unpadded sequence: run the padded batch and gather it there (libtorch 1.13's
  // packed-sequence LSTM is several times slower on CPU than the padded one).
  torch::Tensor out = std::get<0>(lstm->forward(sequences));  // (N, S, hidden)
  torch::Tensor last = (lengths.to(torch::kInt64) - 1).clamp_min(0).view({-1, 1, 1}).expand({-1, 1, out.size(2)});
  return out.gather(1, last).squeeze(1);
}

ActorImpl::ActorImpl(int input, int hidden, const std::vector<int>& widths) {
  // Registered under "lstm" directly (not "encoder.lstm") so parameter names match the policy
  // file's.
  encoder = SequenceEncoder(input, hidden);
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
