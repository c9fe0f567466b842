#include "armada/learn/policy.hpp"

#include "armada/learn/features.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <stdexcept>

using namespace armada;

namespace {
float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// The LSTM + tanh MLP written out step by step for one sequence.
std::vector<float> reference(const PolicyWeights& w, const std::vector<float>& seq, int length) {
  const int H = w.hidden, I = w.input_size;
  Eigen::VectorXf h = Eigen::VectorXf::Zero(H), c = Eigen::VectorXf::Zero(H);
  for (int t = 0; t < length; ++t) {
    const Eigen::Map<const Eigen::VectorXf> x(seq.data() + t * I, I);
    const Eigen::VectorXf g = w.weight_ih * x + w.weight_hh * h + w.bias_ih + w.bias_hh;
    for (int j = 0; j < H; ++j) {
      const float i = sigmoid(g[j]), f = sigmoid(g[H + j]), gg = std::tanh(g[2 * H + j]), o = sigmoid(g[3 * H + j]);
      c[j] = f * c[j] + i * gg;
      h[j] = o * std::tanh(c[j]);
    }
  }
  Eigen::VectorXf y = h;
  for (size_t k = 0; k < w.mlp_weights.size(); ++k) y = (w.mlp_weights[k] * y + w.mlp_biases[k]).array().tanh();
  return std::vector<float>(y.data(), y.data() + y.size());
}
}  // namespace

TEST(Policy, BatchedVariableLengthForwardMatchesTheStepByStepReference) {
  const PolicyWeights w = PolicyWeights::random(40, {24, 16}, 3);
  Policy policy(w);
  const int count = 7, S = 5, I = w.input_size;
  std::vector<float> obs(static_cast<size_t>(count) * S * I, 0.0f);
  std::vector<std::int32_t> len{3, 0, 5, 1, 5, 2, 4};
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int a = 0; a < count; ++a) {
    for (int k = 0; k < len[a] * I; ++k) obs[static_cast<size_t>(a) * S * I + k] = u(rng);
  }
  std::vector<float> out(count * 12);
  policy.forward(obs.data(), len.data(), count, S, out.data());
  for (int a = 0; a < count; ++a) {
    const std::vector<float> seq(obs.begin() + static_cast<long>(a) * S * I, obs.begin() + static_cast<long>(a + 1) * S * I);
    const std::vector<float> ref = len[a] ? reference(w, seq, len[a]) : std::vector<float>(12, 0.0f);
    for (int j = 0; j < 12; ++j) EXPECT_NEAR(out[a * 12 + j], ref[j], 1e-5) << "arm " << a << " output " << j;
  }
  std::vector<double> actions(count * 6);
  policy.act(obs.data(), len.data(), count, S, actions.data());
  EXPECT_FLOAT_EQ(static_cast<float>(actions[6 * 2 + 3]), out[12 * 2 + 3]);
}

// The products' blocks of rows and panels of columns, with their remainders: 29 arms (blocks of
// rows and the one or two left over), a hidden size whose gates are not a whole number of panels,
// a mixture head of 13 x 3 outputs and a feature-extended input.
TEST(Policy, ManyArmsAndOddSizesMatchTheReference) {
  const PolicyWeights w = PolicyWeights::random(70, {33, 20}, 5, features::kRelativeTarget, 3);
  Policy policy(w);
  const int count = 29, S = 6, E = policy.element_size(), O = policy.output_size();
  std::vector<float> obs(static_cast<size_t>(count) * S * E, 0.0f);
  std::vector<std::int32_t> len(count);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int a = 0; a < count; ++a) {
    len[a] = static_cast<std::int32_t>(rng() % (S + 1));
    for (int k = 0; k < len[a] * E; ++k) obs[static_cast<size_t>(a) * S * E + k] = u(rng);
  }
  std::vector<float> out(static_cast<size_t>(count) * O);
  policy.forward(obs.data(), len.data(), count, S, out.data());
  for (int a = 0; a < count; ++a) {
    // The reference takes the network's input: each element with its features appended.
    std::vector<float> seq(static_cast<size_t>(S) * w.input_size, 0.0f);
    for (int t = 0; t < len[a]; ++t) {
      const float* element = obs.data() + (static_cast<size_t>(a) * S + t) * E;
      std::copy(element, element + E, seq.begin() + static_cast<long>(t) * w.input_size);
      features::compute(element, w.features, seq.data() + static_cast<size_t>(t) * w.input_size + E);
    }
    const std::vector<float> ref = len[a] ? reference(w, seq, len[a]) : std::vector<float>(O, 0.0f);
    for (int j = 0; j < O; ++j) EXPECT_NEAR(out[a * O + j], ref[j], 1e-5) << "arm " << a << " output " << j;
  }
}

TEST(Policy, FilesRoundTripAndCorruptionIsRejected) {
  const PolicyWeights w = PolicyWeights::random(16, {8}, 4);
  const std::string path = ::testing::TempDir() + "/armada_policy_test.policy";
  save_policy_weights(w, path);
  const PolicyWeights back = load_policy_weights(path);
  EXPECT_EQ(back.weight_ih, w.weight_ih);
  EXPECT_EQ(back.weight_hh, w.weight_hh);
  ASSERT_EQ(back.mlp_weights.size(), 2u);
  EXPECT_EQ(back.mlp_weights[1], w.mlp_weights[1]);
  EXPECT_EQ(back.mlp_biases[0], w.mlp_biases[0]);
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(64);
    f.put('\x7f');
  }
  EXPECT_THROW(load_policy_weights(path), std::invalid_argument);
  std::remove(path.c_str());
  EXPECT_THROW(load_policy_weights(path), std::invalid_argument);
  PolicyWeights bad = w;
  bad.mlp_weights[0].resize(8, 3);
  EXPECT_THROW(Policy{bad}, std::invalid_argument);
}

TEST(Policy, AMixtureHeadActsOnItsLikeliestComponentsMean) {
  const int K = 3;
  PolicyWeights w = PolicyWeights::random(24, {16}, 5, 0, K);
  ASSERT_EQ(w.mlp_biases.back().size(), 13 * K);
  const int count = 4, S = 3, I = w.input_size;
  std::vector<float> obs(static_cast<size_t>(count) * S * I);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(-1, 1);
  for (float& x : obs) x = u(rng);
  std::vector<std::int32_t> len{3, 1, 2, 3};
  for (int winner = 0; winner < K; ++winner) {
    // The last layer's logit biases decide: the winner's saturates at +1, the others' at -1.
    for (int k = 0; k < K; ++k) w.mlp_biases.back()[12 * K + k] = k == winner ? 50.0f : -50.0f;
    Policy policy(w);
    EXPECT_EQ(policy.components(), K);
    std::vector<float> out(static_cast<size_t>(count) * 13 * K);
    policy.forward(obs.data(), len.data(), count, S, out.data());
    std::vector<double> actions(count * 6);
    policy.act(obs.data(), len.data(), count, S, actions.data());
    for (int a = 0; a < count; ++a) {
      for (int j = 0; j < 6; ++j) {
        EXPECT_FLOAT_EQ(static_cast<float>(actions[a * 6 + j]), out[a * 13 * K + 6 * winner + j])
            << "winner " << winner << " arm " << a << " joint " << j;
      }
    }
  }
  // The component means differ, so acting on another component would have shown above.
  Policy policy(w);
  std::vector<float> out(static_cast<size_t>(count) * 13 * K);
  policy.forward(obs.data(), len.data(), count, S, out.data());
  EXPECT_GT(std::abs(out[0] - out[6]), 1e-4f);
}

TEST(Policy, MixtureFilesKeepTheirComponentsAndBadHeadsAreRefused) {
  const std::string path = ::testing::TempDir() + "/armada_policy_mixture.policy";
  auto version_of = [&](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    char bytes[12];
    f.read(bytes, 12);
    std::uint32_t v;
    std::memcpy(&v, bytes + 8, 4);
    return v;
  };
  const PolicyWeights mix = PolicyWeights::random(16, {8}, 6, 0, 5);
  save_policy_weights(mix, path);
  EXPECT_EQ(version_of(path), 3u);
  const PolicyWeights back = load_policy_weights(path);
  EXPECT_EQ(back.components, 5);
  EXPECT_EQ(back.mlp_weights.back(), mix.mlp_weights.back());
  EXPECT_EQ(Policy(back).output_size(), 65);
  // A one-Gaussian head keeps the version 2 format.
  save_policy_weights(PolicyWeights::random(16, {8}, 6), path);
  EXPECT_EQ(version_of(path), 2u);
  EXPECT_EQ(load_policy_weights(path).components, 1);
  std::remove(path.c_str());

  EXPECT_THROW(PolicyWeights::random(16, {8}, 6, 0, 0), std::invalid_argument);
  EXPECT_THROW(PolicyWeights::random(16, {8}, 6, 0, kMaxComponents + 1), std::invalid_argument);
  PolicyWeights bad = mix;
  bad.components = 4;  // 65 outputs are not a 4-component head's 52
  EXPECT_THROW(Policy{bad}, std::invalid_argument);
  bad.components = 0;
  EXPECT_THROW(Policy{bad}, std::invalid_argument);
}

TEST(Policy, SamplingDrawsMixtureComponentsByTheirWeights) {
  const int K = 3;
  PolicyWeights w = PolicyWeights::random(8, {8}, 7, 0, K);
  // Logit outputs independent of the input: tanh(bias) for zero weights.
  const float logits[K] = {0.10f, 0.0f, -0.05f};  // after the scale: 1.0, 0.0, -0.5
  for (int k = 0; k < K; ++k) {
    w.mlp_weights.back().row(12 * K + k).setZero();
    w.mlp_biases.back()[12 * K + k] = std::atanh(logits[k]);
  }
  Policy policy(w);
  const int count = 6000, S = 1, I = w.input_size;
  std::vector<float> obs(static_cast<size_t>(count) * S * I, 0.1f);
  std::vector<std::int32_t> len(count, 1);
  std::vector<float> out(static_cast<size_t>(count) * 13 * K);
  policy.forward(obs.data(), len.data(), count, S, out.data());
  std::vector<double> actions(count * 6);
  auto component_of = [&](int a) {
    for (int k = 0; k < K; ++k) {
      if (static_cast<float>(actions[a * 6]) == out[a * 13 * K + 6 * k]) return k;
    }
    return -1;
  };
  ASSERT_EQ(policy.temperature(), 0.0);
  policy.act(obs.data(), len.data(), count, S, actions.data());
  EXPECT_EQ(component_of(0), 0);  // deterministic: the largest logit

  for (double T : {1.0, 2.0}) {
    policy.set_sampling(T, 11);
    policy.act(obs.data(), len.data(), count, S, actions.data());
    std::vector<int> hits(K, 0);
    for (int a = 0; a < count; ++a) {
      const int k = component_of(a);
      ASSERT_GE(k, 0) << "arm " << a << " acted on no component's mean";
      ++hits[k];
    }
    double z = 0;
    for (int k = 0; k < K; ++k) z += std::exp(kMixtureLogitScale * logits[k] / T);
    for (int k = 0; k < K; ++k) {
      const double p = std::exp(kMixtureLogitScale * logits[k] / T) / z;
      const double sd = std::sqrt(p * (1 - p) / count);
      EXPECT_NEAR(hits[k] / static_cast<double>(count), p, 4 * sd) << "T " << T << " component " << k;
    }
  }
  // The same seed draws the same components.
  std::vector<double> again(count * 6);
  policy.set_sampling(2.0, 11);
  policy.act(obs.data(), len.data(), count, S, again.data());
  EXPECT_EQ(again, actions);
  EXPECT_THROW(policy.set_sampling(-1.0, 0), std::invalid_argument);
  EXPECT_THROW(policy.set_sampling(std::nan(""), 0), std::invalid_argument);

  // A single-Gaussian head acts on its mean at any temperature.
  Policy single(PolicyWeights::random(8, {8}, 7));
  std::vector<float> out1(static_cast<size_t>(count) * 12);
  single.forward(obs.data(), len.data(), 4, S, out1.data());
  single.set_sampling(1.0, 3);
  single.act(obs.data(), len.data(), 4, S, actions.data());
  for (int j = 0; j < 6; ++j) EXPECT_FLOAT_EQ(static_cast<float>(actions[j]), out1[j]);
}
