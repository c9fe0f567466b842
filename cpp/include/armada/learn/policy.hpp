// The decentralized policy's deployment forward pass (paper section 4.3, supplementary section 8),
// in Eigen: no libtorch. One set of weights serves every arm; calls are batched over all arms
// of all envs.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace armada {

/// Weights of the policy network: an LSTM (input 107, `hidden` units, one layer, zero initial
/// state) over an arm's neighbour sequence, whose final hidden state feeds an MLP with a tanh
/// after every layer. The first 6 outputs are the action mean (rad, in [-1, 1]); the rest
/// parametrise the Gaussian's spread during training. Matrices are row-major float32, with
/// PyTorch's conventions: LSTM gate order (input, forget, cell, output), weight_ih (4H x 107),
/// weight_hh (4H x H), both biases (4H); layer k of the MLP maps x to tanh(W_k x + b_k).
/// With input features (learn/features.hpp), each element is extended by its features before
/// the LSTM, whose input is then 107 + features::extra_size(features) floats.
///
/// A mixture head (`components` = K > 1) outputs K Gaussians instead of one: 13 K outputs, the
/// K means (6 each, component-major) first, then the K spreads (6 each), then K mixture logits
/// (each kMixtureLogitScale times its tanh output). The deterministic action is the mean of the
/// component with the largest logit: one of the answers the network holds, never their average.
struct PolicyWeights {
  /// LSTM input floats: the element's, plus its features'.
  int input_size = 107;
  /// Input feature bits (learn/features.hpp; 0: the paper's raw element).
  std::uint32_t features = 0;
  /// LSTM hidden units (the paper: 256).
  int hidden = 256;
  /// LSTM input-to-hidden weights (4H x input_size).
  Eigen::MatrixXf weight_ih;
  /// LSTM hidden-to-hidden weights (4H x H).
  Eigen::MatrixXf weight_hh;
  /// LSTM biases (4H each).
  Eigen::VectorXf bias_ih, bias_hh;
  /// MLP layers (the paper: 256 -> 128 -> 64 -> 12).
  std::vector<Eigen::MatrixXf> mlp_weights;
  /// MLP biases.
  std::vector<Eigen::VectorXf> mlp_biases;
  /// Gaussians in the action head: 1 (the paper's: 12 outputs, the first 6 the mean) or K > 1
  /// (a mixture: 13 K outputs, see above).
  int components = 1;

  /// Random weights (uniform in +-1/sqrt(fan_in), as PyTorch initialises), for tests and
  /// benchmarks. `mlp` lists the hidden MLP widths; the output has head_outputs(components) units
  /// (12 for the paper's head); `features` are the input feature bits.
  static PolicyWeights random(int hidden, const std::vector<int>& mlp, std::uint64_t seed,
                              std::uint32_t features = 0, int components = 1);
  /// Outputs of an action head of `components` Gaussians: 12 for one, 13 per component for a
  /// mixture. Throws std::invalid_argument for components < 1 or > kMaxComponents.
  static int head_outputs(int components);
  /// Throws std::invalid_argument when the shapes do not chain.
  void validate() const;
  /// Floats per observation element (input_size less the features').
  int element_size() const;
};

/// The scale of a mixture head's logits: logit = kMixtureLogitScale * tanh(output), so that
/// mixture weights can differ by up to e^(2 * kMixtureLogitScale).
constexpr float kMixtureLogitScale = 10.0f;
/// The most Gaussians an action head may hold.
constexpr int kMaxComponents = 64;

/// Reads and writes policy files. Format (little endian): the 8 bytes "ARMADAPL", uint32
/// version (2, or 3 for a mixture head), uint32 input_size, uint32 hidden, uint32 number of MLP
/// layers, uint32 feature bits (absent in version 1 files, which have none), uint32 components
/// (version 3 only; 1 in earlier versions; every version loads), then per layer
/// uint32 (rows, cols); then float32 arrays in this order: weight_ih, weight_hh, bias_ih,
/// bias_hh, and each MLP layer's weight then bias (row-major); then a uint32 CRC-32 of every
/// byte before it.
PolicyWeights load_policy_weights(const std::string& path);
/// Writes weights in the format load_policy_weights reads (atomically: a temporary file, then
/// a rename).
void save_policy_weights(const PolicyWeights& weights, const std::string& path);

/// The policy's batched forward pass. Not thread-safe (it owns scratch buffers): one per thread.
class Policy {
 public:
  /// A policy with these weights (validated).
  explicit Policy(PolicyWeights weights);
  /// Loads a policy file (see load_policy_weights).
  static Policy load(const std::string& path) { return Policy(load_policy_weights(path)); }

  /// Network outputs for `count` arms: arm a's sequence is observations[(a * seq_capacity + k) *
  /// element_size()] for k < lengths[a] (the env's layout, see env/observation.hpp); writes
  /// outputs[a * output_size() + j]. Arms with length 0 get zero outputs.
  void forward(const float* observations, const std::int32_t* lengths, int count, int seq_capacity, float* outputs);
  /// Actions (count x 6, rad): the first 6 outputs of forward, or with a mixture head the mean
  /// of the component with the largest logit. With a sampling temperature T > 0 (set_sampling)
  /// a mixture head instead draws each arm's component, with probabilities softmax(logit / T),
  /// and takes its mean: the arms of a team that face the same choice no longer all make the
  /// same one, which breaks deadlocks. A single-Gaussian head always acts on its mean.
  void act(const float* observations, const std::int32_t* lengths, int count, int seq_capacity, double* actions);
  /// Sets the sampling temperature of act (0: deterministic, the default; > 0: draw mixture
  /// components) and reseeds its random stream. Throws std::invalid_argument for a negative or
  /// non-finite temperature.
  void set_sampling(double temperature, std::uint64_t seed);
  /// The sampling temperature (0: deterministic).
  double temperature() const { return temperature_; }

  /// Gaussians in the action head (1: the paper's).
  int components() const { return w_.components; }
  /// Outputs per arm (12 for the paper's network, 13 per component for a mixture head).
  int output_size() const { return static_cast<int>(w_.mlp_biases.back().size()); }
  /// The weights.
  const PolicyWeights& weights() const { return w_; }
  /// Floats per observation element (107).
  int element_size() const { return element_size_; }

  /// A weight matrix W (outputs x inputs) packed for the products X W^T: panels of `panel`
  /// output columns (four of the build's vectors), each the inputs x panel block of W^T stored
  /// contiguously (zeros past the last output), so that a product streams one small panel at a
  /// time for every row of X.
  struct Packed {
    int inputs = 0, outputs = 0, panel = 0;
    Eigen::VectorXf data;  // panel p, input k, column j at (p * inputs + k) * panel + j
    explicit Packed(const Eigen::MatrixXf& weight = Eigen::MatrixXf());
  };

 private:
  PolicyWeights w_;
  int element_size_ = 107;
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Packed ih_, hh_;
  std::vector<Packed> mlp_;
  Eigen::VectorXf bias_;  // bias_ih + bias_hh
  RowMatrix x_, xproj_, h_, c_, layer_a_, layer_b_, out_;
  std::vector<int> order_;
  double temperature_ = 0;
  std::mt19937_64 rng_{0};
  std::vector<double> weight_;  // a sampling mixture's component weights of one arm
};

}  // namespace armada
