// The policy and Q networks of paper section 4.3 / supplementary section 8 in libtorch (built
// only with ARMADA_WITH_TORCH; the deployment forward pass without libtorch is learn/policy.hpp).
#pragma once

#include <torch/torch.h>

#include <vector>

namespace armada {

/// Encodes variable-length neighbour sequences with a one-layer LSTM (zero initial state) and
/// returns each sequence's final hidden state: the output at step length - 1 of the end-padded
/// batch, which padding never reaches (a mask by gathering; packing is slower in libtorch 1.13).
struct SequenceEncoderImpl : torch::nn::Module {
  /// An encoder of `input` floats per element into `hidden` units.
  SequenceEncoderImpl(int input, int hidden);
  /// Final hidden states (N, hidden) of sequences (N, S, input) with lengths (N,) >= 1.
  torch::Tensor forward(const torch::Tensor& sequences, const torch::Tensor& lengths);
  /// The LSTM.
  torch::nn::LSTM lstm{nullptr};
};
TORCH_MODULE(SequenceEncoder);

/// The actor: encoder, then an MLP with a tanh after every layer (the paper: 256 -> 128 -> 64 ->
/// 12, the first 6 outputs the action mean). Parameter names match armada.Policy.from_arrays:
/// lstm.{weight_ih,weight_hh,bias_ih,bias_hh}_l0 and mlp.{k}.{weight,bias}.
struct ActorImpl : torch::nn::Module {
  /// An actor with `hidden` LSTM units and the given MLP widths (the last is the output size).
  ActorImpl(int input, int hidden, const std::vector<int>& widths);
  /// Network outputs (N, widths.back()).
  torch::Tensor forward(const torch::Tensor& sequences, const torch::Tensor& lengths);
  /// The encoder.
  SequenceEncoder encoder{nullptr};
  /// The MLP layers.
  torch::nn::ModuleList mlp;
};
TORCH_MODULE(Actor);

}  // namespace armada
