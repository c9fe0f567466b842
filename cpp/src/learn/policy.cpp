#include "armada/learn/policy.hpp"

#include "armada/learn/binary_file.hpp"
#include "armada/learn/features.hpp"
#include "armada/env/observation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <random>
#include <stdexcept>

namespace armada {

namespace {

constexpr char kMagic[8] = {'A', 'R', 'M', 'A', 'D', 'A', 'P', 'L'};
constexpr std::uint32_t kVersion = 2;
constexpr std::uint32_t kMixtureVersion = 3;  // adds the head's components to version 2's header

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("policy: " + what); }

// The arrays of a weights object in file order, with their shapes (rows, cols).
template <typename W, typename F>
void for_each_array(W& w, F&& f) {
  f(w.weight_ih.data(), w.weight_ih.rows(), w.weight_ih.cols(), true);
  f(w.weight_hh.data(), w.weight_hh.rows(), w.weight_hh.cols(), true);
  f(w.bias_ih.data(), w.bias_ih.size(), 1, false);
  f(w.bias_hh.data(), w.bias_hh.size(), 1, false);
  for (size_t k = 0; k < w.mlp_weights.size(); ++k) {
    f(w.mlp_weights[k].data(), w.mlp_weights[k].rows(), w.mlp_weights[k].cols(), true);
    f(w.mlp_biases[k].data(), w.mlp_biases[k].size(), 1, false);
  }
}

}  // namespace

int PolicyWeights::head_outputs(int components) {
  if (components < 1 || components > kMaxComponents) {
    fail("expected 1 to " + std::to_string(kMaxComponents) + " components in the action head, got " +
         std::to_string(components));
  }
  return components == 1 ? 12 : 13 * components;
}

PolicyWeights PolicyWeights::random(int hidden, const std::vector<int>& mlp, std::uint64_t seed,
                                    std::uint32_t features, int components) {
  PolicyWeights w;
  w.components = components;
  w.hidden = hidden;
  w.features = features;
  w.input_size = obs::kElementSize + features::extra_size(features);
  std::mt19937_64 rng(seed);
  auto fill = [&](float* p, long n, int fan_in) {
    std::uniform_real_distribution<float> u(-1.0f / std::sqrt(static_cast<float>(fan_in)),
                                            1.0f / std::sqrt(static_cast<float>(fan_in)));
    for (long i = 0; i < n; ++i) p[i] = u(rng);
  };
  w.weight_ih.resize(4 * hidden, w.input_size);
  w.weight_hh.resize(4 * hidden, hidden);
  w.bias_ih.resize(4 * hidden);
  w.bias_hh.resize(4 * hidden);
  fill(w.weight_ih.data(), w.weight_ih.size(), hidden);
  fill(w.weight_hh.data(), w.weight_hh.size(), hidden);
  fill(w.bias_ih.data(), w.bias_ih.size(), hidden);
  fill(w.bias_hh.data(), w.bias_hh.size(), hidden);
  int in = hidden;
  std::vector<int> widths = mlp;
  widths.push_back(head_outputs(components));
  for (int out : widths) {
    w.mlp_weights.emplace_back(out, in);
    w.mlp_biases.emplace_back(out);
    fill(w.mlp_weights.back().data(), w.mlp_weights.back().size(), in);
    fill(w.mlp_biases.back().data(), out, in);
    in = out;
  }
  return w;
}

void PolicyWeights::validate() const {
  const long H = hidden;
  if (input_size < 1 || hidden < 1) fail("expected positive input and hidden sizes");
  if (features & ~features::kAll) fail("undefined input feature bits " + std::to_string(features & ~features::kAll));
  if (element_size() < obs::kElementSize) {
    fail("expected an input of at least 107 floats plus the features' " +
         std::to_string(features::extra_size(features)) + ", got " + std::to_string(input_size));
  }
  if (weight_ih.rows() != 4 * H || weight_ih.cols() != input_size) fail("expected weight_ih of 4H x input_size");
  if (weight_hh.rows() != 4 * H || weight_hh.cols() != H) fail("expected weight_hh of 4H x H");
  if (bias_ih.size() != 4 * H || bias_hh.size() != 4 * H) fail("expected LSTM biases of 4H");
  if (mlp_weights.empty() || mlp_weights.size() != mlp_biases.size()) fail("expected MLP layers with biases");
  long in = H;
  for (size_t k = 0; k < mlp_weights.size(); ++k) {
    if (mlp_weights[k].cols() != in || mlp_biases[k].size() != mlp_weights[k].rows()) {
      fail("MLP layer " + std::to_string(k) + " does not chain: expected " + std::to_string(in) + " inputs");
    }
    in = mlp_weights[k].rows();
  }
  if (components < 1 || components > kMaxComponents) {
    fail("expected 1 to " + std::to_string(kMaxComponents) + " components in the action head");
  }
  if (components == 1 && in < 6) fail("expected at least 6 outputs (the action mean)");
  if (components > 1 && in != 13L * components) {
    fail("a mixture head of " + std::to_string(components) + " components has " + std::to_string(13 * components) +
         " outputs, got " + std::to_string(in));
  }
}

int PolicyWeights::element_size() const {
  return input_size - ((features & ~features::kAll) ? 0 : features::extra_size(features));
}

PolicyWeights load_policy_weights(const std::string& path) {
  std::vector<unsigned char> bytes;
  try {
    bytes = read_file(path);
  } catch (const std::runtime_error&) {
    fail("cannot open " + path);
  }
  size_t pos = 0;
  auto take = [&](void* out, size_t n) {
    if (pos + n > bytes.size()) fail(path + " is truncated");
    std::memcpy(out, bytes.data() + pos, n);
    pos += n;
  };
  char magic[8];
  take(magic, 8);
  if (std::memcmp(magic, kMagic, 8) != 0) fail(path + " is not an armada policy file");
  // The CRC-32 of everything before it ends the file: a damaged file is refused before any of
  // its sizes is believed.
  if (bytes.size() < 8 + 4 * 4 + 4) fail(path + " is truncated");
  {
    std::uint32_t stored;
    std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
    if (crc32(bytes.data(), bytes.size() - 4) != stored) fail(path + " is corrupt (CRC mismatch) or truncated");
  }
  std::uint32_t version, input, hidden, layers;
  take(&version, 4);
  if (version < 1 || version > kMixtureVersion) fail("unsupported policy file version " + std::to_string(version));
  take(&input, 4);
  take(&hidden, 4);
  take(&layers, 4);
  std::uint32_t feature_bits = 0;
  if (version >= 2) take(&feature_bits, 4);
  std::uint32_t components = 1;
  if (version >= 3) take(&components, 4);
  if (components == 0 || components > static_cast<std::uint32_t>(kMaxComponents)) {
    fail(path + " has an implausible number of head components");
  }
  if (input == 0 || hidden == 0 || layers == 0 || layers > 64 || hidden > 65536 || input > 65536) {
    fail(path + " has implausible sizes");
  }
  // The arrays the header declares must fit in the file before anything is allocated for them.
  {
    const size_t H = hidden, header = pos + static_cast<size_t>(layers) * 8;
    if (header > bytes.size()) fail(path + " is truncated");
    size_t floats = 4 * H * input + 4 * H * H + 8 * H;
    for (std::uint32_t k = 0; k < layers; ++k) {
      std::uint32_t rc[2];
      std::memcpy(rc, bytes.data() + pos + k * 8, 8);
      if (rc[0] == 0 || rc[1] == 0 || rc[0] > 65536 || rc[1] > 65536) fail(path + " has implausible layer sizes");
      floats += static_cast<size_t>(rc[0]) * rc[1] + rc[0];
    }
    if (header + floats * sizeof(float) + 4 != bytes.size()) fail(path + " has sizes that do not match its length");
  }
  PolicyWeights w;
  w.input_size = static_cast<int>(input);
  w.features = feature_bits;
  w.components = static_cast<int>(components);
  w.hidden = static_cast<int>(hidden);
  w.weight_ih.resize(4 * hidden, input);
  w.weight_hh.resize(4 * hidden, hidden);
  w.bias_ih.resize(4 * hidden);
  w.bias_hh.resize(4 * hidden);
  for (std::uint32_t k = 0; k < layers; ++k) {
    std::uint32_t rows, cols;
    take(&rows, 4);  // checked above
    take(&cols, 4);
    w.mlp_weights.emplace_back(rows, cols);
    w.mlp_biases.emplace_back(rows);
  }
  for_each_array(w, [&](float* data, long rows, long cols, bool matrix) {
    // Row-major on disk; Eigen's default is column-major.
    std::vector<float> buf(static_cast<size_t>(rows * cols));
    take(buf.data(), buf.size() * sizeof(float));
    for (long r = 0; r < rows; ++r) {
      for (long c = 0; c < cols; ++c) data[matrix ? c * rows + r : r] = buf[r * cols + c];
    }
  });
  // The CRC (checked first) and the length check above leave exactly the CRC's 4 bytes here.
  w.validate();
  return w;
}

void save_policy_weights(const PolicyWeights& w, const std::string& path) {
  w.validate();
  std::vector<unsigned char> bytes;
  auto put = [&](const void* p, size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    bytes.insert(bytes.end(), c, c + n);
  };
  put(kMagic, 8);
  // A single-Gaussian head keeps version 2, so that such files stay readable by earlier builds.
  const bool mixture = w.components > 1;
  const std::uint32_t header[5] = {mixture ? kMixtureVersion : kVersion, static_cast<std::uint32_t>(w.input_size),
                                   static_cast<std::uint32_t>(w.hidden),
                                   static_cast<std::uint32_t>(w.mlp_weights.size()), w.features};
  put(header, sizeof(header));
  if (mixture) {
    const auto components = static_cast<std::uint32_t>(w.components);
    put(&components, 4);
  }
  for (const auto& m : w.mlp_weights) {
    const std::uint32_t shape[2] = {static_cast<std::uint32_t>(m.rows()), static_cast<std::uint32_t>(m.cols())};
    put(shape, sizeof(shape));
  }
  for_each_array(w, [&](const float* data, long rows, long cols, bool matrix) {
    for (long r = 0; r < rows; ++r) {
      for (long c = 0; c < cols; ++c) put(&data[matrix ? c * rows + r : r], sizeof(float));
    }
  });
  const std::uint32_t crc = crc32(bytes.data(), bytes.size());
  put(&crc, 4);
  try {
    write_file_atomically(path, bytes);
  } catch (const std::runtime_error& e) {
    fail(e.what());
  }
}

namespace {

// The products' blocking, sized to the build's vector registers: an output block of kRows rows
// by kPanel columns (four vectors) is 16 accumulators on AVX-512 (32 registers) and 8 on AVX2
// (16 registers), with room for the panel's row and the broadcast input.
#if defined(__AVX512F__)
constexpr int kPanel = 64;
constexpr int kRows = 6;
#elif defined(__AVX__)
constexpr int kPanel = 32;
constexpr int kRows = 2;
#else
constexpr int kPanel = 16;
constexpr int kRows = 2;
#endif

}  // namespace

Policy::Packed::Packed(const Eigen::MatrixXf& weight)
    : inputs(static_cast<int>(weight.cols())), outputs(static_cast<int>(weight.rows())), panel(kPanel) {
  const int panels = (outputs + kPanel - 1) / kPanel;
  data.setZero(static_cast<long>(panels) * inputs * kPanel);
  for (int p = 0; p < panels; ++p) {
    for (int k = 0; k < inputs; ++k) {
      for (int j = 0; j < kPanel && p * kPanel + j < outputs; ++j) {
        data[(static_cast<long>(p) * inputs + k) * kPanel + j] = weight(p * kPanel + j, k);
      }
    }
  }
}

Policy::Policy(PolicyWeights weights) : w_(std::move(weights)) {
  w_.validate();
  element_size_ = w_.element_size();
  bias_ = w_.bias_ih + w_.bias_hh;
  ih_ = Packed(w_.weight_ih);
  hh_ = Packed(w_.weight_hh);
  for (const auto& m : w_.mlp_weights) mlp_.emplace_back(m);
}

namespace {

// out (R rows of the panel's columns, row stride N) += X (R x K, row-major) * panel (K x kPanel):
// an R x kPanel block of outputs stays in vector registers while the panel's rows stream past.
// Each output sums its K products in order, then adds them to out.
template <int R>
void add_panel_rows(const float* X, int K, const float* panel, int cols, float* out, int N) {
  float acc[R][kPanel] = {};
  for (int k = 0; k < K; ++k) {
    const float* w = panel + static_cast<size_t>(k) * kPanel;
    for (int r = 0; r < R; ++r) {
      const float xr = X[static_cast<size_t>(r) * K + k];
#pragma omp simd
      for (int j = 0; j < kPanel; ++j) acc[r][j] += xr * w[j];
    }
  }
  for (int r = 0; r < R; ++r) {
    float* o = out + static_cast<size_t>(r) * N;
    if (cols == kPanel) {
#pragma omp simd
      for (int j = 0; j < kPanel; ++j) o[j] += acc[r][j];
    } else {
      for (int j = 0; j < cols; ++j) o[j] += acc[r][j];
    }
  }
}

// out (rows x N, row-major, preset) += X (rows x K) * W^T, W packed. A policy decision multiplies
// tens of rows by weights of up to a megabyte: panel by panel, so that each panel is read from
// the cache for every block of rows rather than the whole matrix once per block.
void add_product(const float* X, int rows, const Policy::Packed& W, float* out) {
  const int K = W.inputs, N = W.outputs;
  for (int p = 0, j0 = 0; j0 < N; ++p, j0 += kPanel) {
    const float* panel = W.data.data() + static_cast<size_t>(p) * K * kPanel;
    const int cols = std::min(kPanel, N - j0);
    float* o = out + j0;
    int r = 0;
    for (; r + kRows <= rows; r += kRows) {
      add_panel_rows<kRows>(X + static_cast<size_t>(r) * K, K, panel, cols, o + static_cast<size_t>(r) * N, N);
    }
    for (; r + 2 <= rows; r += 2) {
      add_panel_rows<2>(X + static_cast<size_t>(r) * K, K, panel, cols, o + static_cast<size_t>(r) * N, N);
    }
    if (r < rows) add_panel_rows<1>(X + static_cast<size_t>(r) * K, K, panel, cols, o + static_cast<size_t>(r) * N, N);
  }
}

}  // namespace

void Policy::forward(const float* observations, const std::int32_t* lengths, int count, int seq_capacity,
                     float* outputs) {
  const int I = w_.input_size, E = element_size_, H = w_.hidden, O = output_size();
  std::fill(outputs, outputs + static_cast<size_t>(count) * O, 0.0f);
  // Arms with a sequence, longest first: at step t the arms still running are a prefix, so
  // every recurrent step is one matrix product over a contiguous block.
  order_.clear();
  for (int a = 0; a < count; ++a) {
    if (lengths[a] < 0 || lengths[a] > seq_capacity) throw std::invalid_argument("policy: length out of range");
    if (lengths[a] > 0) order_.push_back(a);
  }
  std::stable_sort(order_.begin(), order_.end(), [&](int a, int b) { return lengths[a] > lengths[b]; });
  const int B = static_cast<int>(order_.size());
  if (B == 0) return;
  const int S = lengths[order_[0]];
  // Inputs time-major: row t * B + b is element t of arm order_[b]. Rows past an arm's length
  // are never read: each step's products take only the arms still running, a prefix of order_.
  x_.resize(static_cast<long>(S) * B, I);
  for (int b = 0; b < B; ++b) {
    const int a = order_[b];
    for (int t = 0; t < lengths[a]; ++t) {
      const float* element = observations + (static_cast<size_t>(a) * seq_capacity + t) * E;
      float* row = x_.row(static_cast<long>(t) * B + b).data();
      std::memcpy(row, element, sizeof(float) * E);
      if (w_.features) features::compute(element, w_.features, row + E);
    }
  }
  // Input projections of every element at once, then the recurrence.
  xproj_.resize(static_cast<long>(S) * B, 4 * H);
  for (int t = 0, rows = B; t < S; ++t) {
    while (rows > 0 && lengths[order_[rows - 1]] <= t) --rows;  // only the arms still running
    xproj_.middleRows(static_cast<long>(t) * B, rows).rowwise() = bias_.transpose();
    add_product(x_.row(static_cast<long>(t) * B).data(), rows, ih_, xproj_.row(static_cast<long>(t) * B).data());
  }
  h_.setZero(B, H);
  c_.setZero(B, H);
  int active = B;
  for (int t = 0; t < S; ++t) {
    while (active > 0 && lengths[order_[active - 1]] <= t) --active;
    // Step t's gates, in place in its rows of the input projections (read by this step only).
    auto gates = xproj_.middleRows(static_cast<long>(t) * B, active);
    if (t > 0) add_product(h_.data(), active, hh_, gates.data());
    // sigmoid(x) = (1 + tanh(x / 2)) / 2 keeps everything on Eigen's vectorised tanh.
    auto g = gates.array();
    const auto i = 0.5f * ((0.5f * g.leftCols(H)).tanh() + 1.0f);
    const auto f = 0.5f * ((0.5f * g.middleCols(H, H)).tanh() + 1.0f);
    const auto cell = g.middleCols(2 * H, H).tanh();
    const auto o = 0.5f * ((0.5f * g.rightCols(H)).tanh() + 1.0f);
    c_.topRows(active).array() = f * c_.topRows(active).array() + i * cell;
    h_.topRows(active).array() = o * c_.topRows(active).array().tanh();
  }
  // The MLP on the final hidden states, a tanh after every layer.
  layer_a_ = h_;
  for (size_t k = 0; k < w_.mlp_weights.size(); ++k) {
    layer_b_.resize(B, mlp_[k].outputs);
    layer_b_.rowwise() = w_.mlp_biases[k].transpose();
    add_product(layer_a_.data(), B, mlp_[k], layer_b_.data());
    layer_a_ = layer_b_.array().tanh();
  }
  for (int b = 0; b < B; ++b) {
    std::memcpy(outputs + static_cast<size_t>(order_[b]) * O, layer_a_.row(b).data(), sizeof(float) * O);
  }
}

void Policy::act(const float* observations, const std::int32_t* lengths, int count, int seq_capacity,
                 double* actions) {
  out_.resize(count, output_size());
  forward(observations, lengths, count, seq_capacity, out_.data());
  const int K = w_.components;
  if (temperature_ > 0 && K > 1) weight_.resize(static_cast<size_t>(K));  // only a sampling mixture draws
  for (int a = 0; a < count; ++a) {
    // A mixture acts on its most likely component's mean (logits follow the means and spreads;
    // the scale does not change which is largest). The first such component wins ties.
    int best = 0;
    for (int k = 1; k < K; ++k) {
      if (out_(a, 12 * K + k) > out_(a, 12 * K + best)) best = k;
    }
    if (temperature_ > 0 && K > 1 && lengths[a] > 0) {
      // Draw the component: weights exp((logit_k - logit_best) / T), the largest 1.
      double total = 0;
      for (int k = 0; k < K; ++k) {
        weight_[k] = std::exp(kMixtureLogitScale * (out_(a, 12 * K + k) - out_(a, 12 * K + best)) / temperature_);
        total += weight_[k];
      }
      double u = std::uniform_real_distribution<double>(0.0, total)(rng_);
      int pick = K - 1;
      for (int k = 0; k < K; ++k) {
        if (u < weight_[k]) {
          pick = k;
          break;
        }
        u -= weight_[k];
      }
      best = pick;
    }
    for (int j = 0; j < 6; ++j) actions[a * 6 + j] = out_(a, 6 * best + j);
  }
}

void Policy::set_sampling(double temperature, std::uint64_t seed) {
  if (!(temperature >= 0) || !std::isfinite(temperature)) {
    throw std::invalid_argument("policy: expected a finite sampling temperature >= 0");
  }
  temperature_ = temperature;
  rng_.seed(seed);
}

}  // namespace armada
