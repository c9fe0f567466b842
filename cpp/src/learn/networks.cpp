#include "armada/learn/networks.hpp"

namespace armada {

SequenceEncoderImpl::SequenceEncoderImpl(int input, int hidden) {
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(input, hidden).num_layers(1).batch_first(true)));
}

torch::Tensor SequenceEncoderImpl::forward(const torch::Tensor& sequences, const torch::Tensor& lengths) {
  auto packed = torch::nn::utils::rnn::pack_padded_sequence(sequences, lengths.to(torch::kCPU).to(torch::kInt64),
                                                            /*batch_first=*/true, /*enforce_sorted=*/false);
  auto out = lstm->forward_with_packed_input(packed);
  // h_n: (layers, N, hidden) in the original batch order.
  return std::get<0>(std::get<1>(out))[0];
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
