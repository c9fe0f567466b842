// The policy and Q networks of paper section 4.3 / supplementary section 8 in libtorch (built
// only with ARMADA_WITH_TORCH; the deployment forward pass without libtorch is learn/policy.hpp).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

namespace armada {

/// Sequences (N, S, E) extended by the input features `flags` of each element
/// (learn/features.hpp): (N, S, E + features::extra_size(flags)); the input itself when flags is 0.
torch::Tensor with_features(const torch::Tensor& sequences, std::uint32_t flags);

/// Encodes variable-length neighbour sequences with a one-layer LSTM (zero initial state) and
/// returns each sequence's final hidden state: the output at step length - 1 of the end-padded
/// batch, which padding never reaches (a mask by gathering; packing is slower in libtorch 1.13).
struct SequenceEncoderImpl : torch::nn::Module {
  /// An encoder of `element` floats per element, extended by the input features `features`
  /// before the LSTM, into `hidden` units.
  SequenceEncoderImpl(int element, int hidden, std::uint32_t features = 0);
  /// Final hidden states (N, hidden) of sequences (N, S, element) with lengths (N,) >= 1.
  torch::Tensor forward(const torch::Tensor& sequences, const torch::Tensor& lengths);
  /// The LSTM.
  torch::nn::LSTM lstm{nullptr};
  /// Input feature bits.
  std::uint32_t features = 0;
};
TORCH_MODULE(SequenceEncoder);

/// The actor: encoder, then an MLP with a tanh after every layer (the paper: 256 -> 128 -> 64 ->
/// 12, the first 6 outputs the action mean). Parameter names match armada.Policy.from_arrays:
/// lstm.{weight_ih,weight_hh,bias_ih,bias_hh}_l0 and mlp.{k}.{weight,bias}.
struct ActorImpl : torch::nn::Module {
  /// An actor of `element`-float elements with input features `features`, `hidden` LSTM units
  /// and the given MLP widths (the last is the output size).
  ActorImpl(int element, int hidden, const std::vector<int>& widths, std::uint32_t features = 0);
  /// Network outputs (N, widths.back()).
  torch::Tensor forward(const torch::Tensor& sequences, const torch::Tensor& lengths);
  /// The encoder.
  SequenceEncoder encoder{nullptr};
  /// The MLP layers.
  torch::nn::ModuleList mlp;
};
TORCH_MODULE(Actor);

/// Mean negative log-likelihood of `actions` (N, 6) under the mixture heads `outputs`
/// (N, 13 K; the layout of learn/policy.hpp's PolicyWeights: K means, K spreads mapped onto
/// variances in [min_variance, max_variance], K logits scaled by kMixtureLogitScale). Cloning
/// by likelihood lets the head keep several answers for one observation where a squared error
/// averages them. Throws std::invalid_argument for bad shapes or variances.
torch::Tensor mixture_nll(const torch::Tensor& outputs, const torch::Tensor& actions, int components,
                          double min_variance, double max_variance);

/// A mixture head's outputs (N, 13 K) split into component means (N, K, 6), variances (N, K, 6)
/// in [min_variance, max_variance] and log mixture weights (N, K).
struct MixtureParts {
  torch::Tensor mean, var, log_weight;
};
/// See MixtureParts; throws std::invalid_argument for bad shapes or variances.
MixtureParts mixture_parts(const torch::Tensor& outputs, int components, double min_variance, double max_variance);
/// Log-densities (N, M) of actions (N, M, 6) under each row's mixture.
torch::Tensor mixture_log_density(const MixtureParts& mixture, const torch::Tensor& actions);

}  // namespace armada
