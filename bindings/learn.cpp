// Bindings of armada/learn's libtorch-free part: the policy's Eigen forward pass and its file
// format (the libtorch kernels live in the separate module armada._learn).
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "armada/env/task_source.hpp"
#include "armada/learn/demonstrations.hpp"
#include "armada/learn/features.hpp"
#include "armada/learn/policy.hpp"
#include "armada/learn/replay_buffer.hpp"
#include "common.hpp"
#include "feature_arrays.hpp"

namespace armada::bindings {

namespace {

// Reads a row-major float matrix (rows, cols) into an Eigen matrix.
Eigen::MatrixXf matrix_of(const py::dict& arrays, const std::string& key, long rows, long cols) {
  if (!arrays.contains(key)) throw py::value_error("expected the array '" + key + "'");
  FloatArray a = FloatArray::ensure(arrays[key.c_str()]);
  if (!a || a.size() != rows * cols || (cols > 1 && a.ndim() != 2) || (cols == 1 && a.ndim() != 1)) {
    throw py::value_error("expected '" + key + "' of shape (" + std::to_string(rows) +
                          (cols > 1 ? ", " + std::to_string(cols) : std::string(",")) + ")");
  }
  Eigen::MatrixXf m(rows, cols);
  for (long r = 0; r < rows; ++r) {
    for (long c = 0; c < cols; ++c) m(r, c) = a.data()[r * cols + c];
  }
  return m;
}

py::array_t<float> array_of(const Eigen::MatrixXf& m, bool vector) {
  py::array_t<float> out = vector ? py::array_t<float>(m.rows()) : py::array_t<float>({m.rows(), m.cols()});
  for (long r = 0; r < m.rows(); ++r) {
    for (long c = 0; c < m.cols(); ++c) out.mutable_data()[r * m.cols() + c] = m(r, c);
  }
  return out;
}

// Observations: a dict with "sequence" (..., S, 107) and "length" (...), or the two arrays.
std::pair<FloatArray, IntArray> observation_arrays(const py::object& obs, const py::object& lengths, int input) {
  py::object seq = obs, len = lengths;
  if (py::isinstance<py::dict>(obs)) {
    py::dict d = obs.cast<py::dict>();
    if (!d.contains("sequence") || !d.contains("length")) {
      throw py::value_error("expected an observation dict with 'sequence' and 'length'");
    }
    seq = d["sequence"];
    len = d["length"];
  }
  if (len.is_none()) throw py::value_error("expected lengths with the observations");
  FloatArray o = FloatArray::ensure(seq);
  IntArray l = IntArray::ensure(len);
  if (!o || o.ndim() < 2 || o.shape(o.ndim() - 1) != input) {
    throw py::value_error("expected observations of shape (..., S, " + std::to_string(input) + ")");
  }
  const py::ssize_t S = o.shape(o.ndim() - 2);
  const py::ssize_t count = S ? o.size() / (S * input) : 0;
  if (!l || l.size() != count || (o.ndim() > 2 && l.ndim() != o.ndim() - 2)) {
    throw py::value_error("expected lengths of shape observations.shape[:-2]");
  }
  for (py::ssize_t i = 0; i < count; ++i) {
    if (l.data()[i] < 0 || l.data()[i] > S) throw py::value_error("expected lengths in [0, S]");
  }
  // The elements a sequence's length covers must be numbers: a NaN or infinity would come back
  // as NaN outputs (and actions) without a word.
  const float* data = o.data();
  for (py::ssize_t i = 0; i < count; ++i) {
    const float* seq = data + i * S * input;
    for (py::ssize_t k = 0; k < static_cast<py::ssize_t>(l.data()[i]) * input; ++k) {
      if (!std::isfinite(seq[k])) {
        throw py::value_error("expected finite observations: sequence " + std::to_string(i) + ", element " +
                              std::to_string(k / input) + ", value " + std::to_string(k % input) +
                              " is NaN or infinite (float64 values beyond float32's range become infinite)");
      }
    }
  }
  return {o, l};
}

}  // namespace

// The replay buffer with its own random stream.
struct PyReplayBuffer {
  SequenceReplayBuffer buffer;
  std::mt19937_64 rng;
  PyReplayBuffer(long capacity, long elements, std::uint64_t seed) : buffer(capacity, elements), rng(seed) {}
};

namespace {

void define_replay_buffer_storage(py::class_<PyReplayBuffer>& c) {
  c
      .def(py::init([](long capacity, long elements, std::uint64_t seed) {
             if (capacity < 1) throw py::value_error("expected capacity >= 1");
             return std::make_unique<PyReplayBuffer>(capacity, elements > 0 ? elements : 8 * capacity, seed);
           }),
           py::arg("capacity"), py::arg("element_capacity") = 0, py::arg("seed") = 0,
           "A buffer of `capacity` transitions and `element_capacity` sequence elements (default 8 per "
           "transition: observation and next observation together).")
      .def("__len__", [](const PyReplayBuffer& b) { return b.buffer.size(); })
      .def_property_readonly("elements", [](const PyReplayBuffer& b) { return b.buffer.elements(); },
                             "Sequence elements held (no padding).")
      .def_property_readonly("capacity", [](const PyReplayBuffer& b) { return b.buffer.capacity(); },
                             "Transition capacity.")
      .def("save", [](const PyReplayBuffer& b, const std::string& path) {
        py::gil_scoped_release release;
        b.buffer.save(path);
      }, py::arg("path"), "Writes every transition, oldest first, to a file (atomically; format ARMADARB v1).")
      .def("load", [](PyReplayBuffer& b, const std::string& path) {
        py::gil_scoped_release release;
        b.buffer.load(path);
      }, py::arg("path"), "Replaces the contents with a save()d file's (a smaller buffer keeps the newest).")
      .def_property("rng_state", [](const PyReplayBuffer& b) {
        std::ostringstream s;
        s << b.rng;
        return s.str();
      }, [](PyReplayBuffer& b, const std::string& state) {
        std::istringstream s(state);
        std::mt19937_64 rng;
        s >> rng;
        if (s.fail()) throw py::value_error("expected a state string from ReplayBuffer.rng_state");
        b.rng = rng;
      }, "The sampling stream's state (a string), to save and restore with the contents.")
      .def("add_batch", [](PyReplayBuffer& b, const py::dict& obs, const py::object& actions, const py::object& rewards,
                           const py::dict& next_obs, const py::object& terminal) {
        FloatArray o = FloatArray::ensure(obs["sequence"]), n = FloatArray::ensure(next_obs["sequence"]);
        IntArray l = IntArray::ensure(obs["length"]), nl = IntArray::ensure(next_obs["length"]);
        DoubleArray a = DoubleArray::ensure(actions), r = DoubleArray::ensure(rewards);
        py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast> t =
            py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(terminal);
        if (!o || !n || o.ndim() < 2 || o.shape(o.ndim() - 1) != 107 || n.ndim() != o.ndim() ||
            !std::equal(o.shape(), o.shape() + o.ndim(), n.shape())) {
          throw py::value_error("expected observation dicts of equal shape (..., S, 107)");
        }
        const py::ssize_t S = o.shape(o.ndim() - 2), count = S ? o.size() / (S * 107) : 0;
        if (S < 1) throw py::value_error("expected observation sequences of at least one element (S >= 1)");
        if (!l || !nl || l.size() != count || nl.size() != count || !a || a.size() != count * 6 || !r ||
            r.size() != count || !t || t.size() != count) {
          throw py::value_error("expected lengths, rewards and terminal flags per arm slot and actions (..., 6)");
        }
        for (py::ssize_t i = 0; i < count; ++i) {
          if (l.data()[i] < 0 || l.data()[i] > S || nl.data()[i] < 0 || nl.data()[i] > S) {
            throw py::value_error("expected sequence lengths in [0, " + std::to_string(S) + "], got " +
                                  std::to_string(l.data()[i]) + " and " + std::to_string(nl.data()[i]) + " in slot " +
                                  std::to_string(i));
          }
        }
        py::gil_scoped_release release;
        return b.buffer.add_batch(o.data(), l.data(), static_cast<int>(count), static_cast<int>(S), a.data(), r.data(),
                                  n.data(), nl.data(), t.data());
      }, py::arg("obs"), py::arg("actions"), py::arg("rewards"), py::arg("next_obs"), py::arg("terminal"),
         "Adds every arm slot's transition of a batched env step (per-arm rewards and terminal flags); "
         "slots with an empty sequence are skipped. Returns the number added.");
}

void define_replay_buffer_sampling(py::class_<PyReplayBuffer>& c) {
  c
      .def("sample", [](PyReplayBuffer& b, int batch) {
        if (batch < 1) throw py::value_error("expected batch >= 1");
        if (b.buffer.size() == 0) throw py::value_error("the replay buffer is empty");
        const int S = b.buffer.max_length();
        py::array_t<float> obs({batch, S, 107}), next({batch, S, 107}), actions({batch, 6}), rewards(batch),
            terminal(batch);
        py::array_t<std::int32_t> len(batch), next_len(batch);
        {
          py::gil_scoped_release release;
          b.buffer.sample(batch, b.rng, S, obs.mutable_data(), len.mutable_data(), actions.mutable_data(),
                          rewards.mutable_data(), next.mutable_data(), next_len.mutable_data(), terminal.mutable_data());
        }
        py::dict d;
        d["obs"] = obs;
        d["length"] = len;
        d["actions"] = actions;
        d["rewards"] = rewards;
        d["next_obs"] = next;
        d["next_length"] = next_len;
        d["terminal"] = terminal;
        return d;
      }, py::arg("batch"), "A uniform batch: obs / next_obs (B, S, 107) padded to the longest stored sequence, "
                          "length / next_length (B,), actions (B, 6), rewards (B,), terminal (B,).")
      .def("record_demonstrations", [](PyReplayBuffer& b, const TaskSource& tasks, const py::object& keys,
                                       const py::object& action_rows, const py::object& action_counts,
                                       const EnvConfig& config) {
        py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast> k =
            py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(keys);
        IntArray counts = IntArray::ensure(action_counts);
        DoubleArray rows = DoubleArray::ensure(action_rows);
        if (!k || !counts || counts.size() != k.size() || !rows || (rows.size() % 6) != 0) {
          throw py::value_error("expected task keys, per-task action counts and action rows (R, 6)");
        }
        const EnvModel model(config);
        int reached = 0;
        py::gil_scoped_release release;
        size_t offset = 0;
        Task task;
        for (py::ssize_t i = 0; i < k.size(); ++i) {
          tasks.get(k.data()[i], task);
          const size_t n = static_cast<size_t>(counts.data()[i]) * task.base_poses.size() * 6;
          if (offset + n > static_cast<size_t>(rows.size())) throw std::invalid_argument("action rows run out");
          std::vector<double> actions(rows.data() + offset, rows.data() + offset + n);
          offset += n;
          if (actions.empty()) continue;
          reached += record_demonstration(model, task, actions, b.buffer).success;
        }
        return reached;
      }, py::arg("tasks"), py::arg("keys"), py::arg("action_rows"), py::arg("action_counts"),
         py::arg("config") = EnvConfig{},
         "Executes each task's demonstration actions through the env and stores every arm's transitions; "
         "returns how many executions reached the targets.");
}

void define_policy_construction(py::class_<Policy>& c) {
  c
      .def_static("load", &Policy::load, py::arg("path"), "Loads a policy file (ARMADAPL format).")
      .def_static("random", [](int hidden, const std::vector<int>& mlp, std::uint64_t seed,
                               const std::vector<std::string>& feature_names, int components) {
        if (hidden < 1) throw py::value_error("expected hidden >= 1");
        return Policy(PolicyWeights::random(hidden, mlp, seed, features::parse(feature_names), components));
      }, py::arg("hidden") = 256, py::arg("mlp") = std::vector<int>{128, 64}, py::arg("seed") = 0,
         py::arg("features") = std::vector<std::string>{}, py::arg("components") = 1,
         "A policy with random weights (PyTorch's uniform initialisation), for tests and benchmarks; "
         "``features`` names its input features (see armada.INPUT_FEATURES); ``components`` > 1 gives "
         "it a mixture head of that many Gaussians.")
      .def_static("from_arrays", [](const py::dict& arrays) {
        FloatArray ih = FloatArray::ensure(arrays.contains("lstm.weight_ih_l0") ? arrays["lstm.weight_ih_l0"]
                                                                                : py::object(py::none()));
        if (!ih || ih.ndim() != 2) throw py::value_error("expected 'lstm.weight_ih_l0' of shape (4H, 107)");
        PolicyWeights w;
        w.hidden = static_cast<int>(ih.shape(0) / 4);
        w.input_size = static_cast<int>(ih.shape(1));
        w.features = feature_bits_of(arrays);
        w.components = components_of(arrays);
        const long H = w.hidden;
        w.weight_ih = matrix_of(arrays, "lstm.weight_ih_l0", 4 * H, w.input_size);
        w.weight_hh = matrix_of(arrays, "lstm.weight_hh_l0", 4 * H, H);
        w.bias_ih = matrix_of(arrays, "lstm.bias_ih_l0", 4 * H, 1);
        w.bias_hh = matrix_of(arrays, "lstm.bias_hh_l0", 4 * H, 1);
        long in = H;
        for (int k = 0;; ++k) {
          const std::string key = "mlp." + std::to_string(k) + ".weight";
          if (!arrays.contains(key)) break;
          FloatArray wk = FloatArray::ensure(arrays[key.c_str()]);
          if (!wk || wk.ndim() != 2) throw py::value_error("expected '" + key + "' to be a matrix");
          w.mlp_weights.push_back(matrix_of(arrays, key, wk.shape(0), in));
          w.mlp_biases.push_back(matrix_of(arrays, "mlp." + std::to_string(k) + ".bias", wk.shape(0), 1));
          in = wk.shape(0);
        }
        return Policy(std::move(w));
      }, py::arg("arrays"),
         "A policy from PyTorch-named arrays: lstm.{weight_ih,weight_hh,bias_ih,bias_hh}_l0 and "
         "mlp.{k}.{weight,bias} for k = 0, 1, ..., and optionally 'features' (the input feature bits) and "
         "'components' (the Gaussians of the action head; 1 when absent).")
      .def("arrays", [](const Policy& p) {
        const PolicyWeights& w = p.weights();
        py::dict d;
        d["lstm.weight_ih_l0"] = array_of(w.weight_ih, false);
        d["lstm.weight_hh_l0"] = array_of(w.weight_hh, false);
        d["lstm.bias_ih_l0"] = array_of(w.bias_ih, true);
        d["lstm.bias_hh_l0"] = array_of(w.bias_hh, true);
        d["features"] = feature_bits_array(w.features);
        d["components"] = components_array(w.components);
        for (size_t k = 0; k < w.mlp_weights.size(); ++k) {
          d[("mlp." + std::to_string(k) + ".weight").c_str()] = array_of(w.mlp_weights[k], false);
          d[("mlp." + std::to_string(k) + ".bias").c_str()] = array_of(w.mlp_biases[k], true);
        }
        return d;
      }, "The weights as PyTorch-named arrays (see from_arrays).")
      .def("save", [](const Policy& p, const std::string& path) { save_policy_weights(p.weights(), path); },
           py::arg("path"), "Writes the policy file (atomically).")
      .def_property_readonly("hidden", [](const Policy& p) { return p.weights().hidden; }, "LSTM hidden units.")
      .def_property_readonly("input_size", [](const Policy& p) { return p.weights().input_size; },
                             "LSTM input floats: the 107-float element plus its features'.")
      .def_property_readonly("element_size", &Policy::element_size,
                             "Floats per observation element it reads (107, the env's).")
      .def_property_readonly("features", [](const Policy& p) { return features::names(p.weights().features); },
                             "Names of the input features the network derives from each element.")
      .def_property_readonly("output_size", &Policy::output_size,
                             "Outputs per arm: 12 for the paper's head, 13 per component for a mixture head.")
      .def_property_readonly("components", &Policy::components,
                             "Gaussians in the action head: 1 (the paper's), or K > 1 for a mixture whose "
                             "outputs are K means, K spreads and K logits; act() takes the likeliest "
                             "component's mean.");
}

void define_policy_inference(py::class_<Policy>& c) {
  c
      .def("set_sampling", &Policy::set_sampling, py::arg("temperature"), py::arg("seed") = 0,
           "Sets act()'s sampling temperature and reseeds its random stream. 0 (the default): deterministic, "
           "the likeliest component's mean. T > 0 with a mixture head: each arm draws its component with "
           "probabilities softmax(logit / T) and acts on its mean, so that arms facing the same choice do not "
           "all make the same one. A single-Gaussian head always acts on its mean. Not carried by arrays() or "
           "files: a runtime setting.")
      .def_property_readonly("temperature", &Policy::temperature, "act()'s sampling temperature (0: deterministic).")
      .def("forward", [](Policy& p, const py::object& obs, const py::object& lengths) {
        auto [o, l] = observation_arrays(obs, lengths, p.element_size());
        const py::ssize_t S = o.shape(o.ndim() - 2), count = S ? o.size() / (S * p.element_size()) : 0;
        std::vector<py::ssize_t> shape(o.shape(), o.shape() + o.ndim() - 2);
        shape.push_back(p.output_size());
        py::array_t<float> out(shape);
        py::gil_scoped_release release;
        p.forward(o.data(), l.data(), static_cast<int>(count), static_cast<int>(S), out.mutable_data());
        return out;
      }, py::arg("observations"), py::arg("lengths") = py::none(),
         "Network outputs (..., output_size) for observations (..., S, 107) with lengths (...), or an "
         "observation dict.")
      .def("act", [](Policy& p, const py::object& obs, const py::object& lengths) {
        auto [o, l] = observation_arrays(obs, lengths, p.element_size());
        const py::ssize_t S = o.shape(o.ndim() - 2), count = S ? o.size() / (S * p.element_size()) : 0;
        std::vector<py::ssize_t> shape(o.shape(), o.shape() + o.ndim() - 2);
        shape.push_back(6);
        py::array_t<double> out(shape);
        py::gil_scoped_release release;
        p.act(o.data(), l.data(), static_cast<int>(count), static_cast<int>(S), out.mutable_data());
        return out;
      }, py::arg("observations"), py::arg("lengths") = py::none(),
         "Deterministic actions (..., 6) for every arm (a mixture head: its likeliest component's mean): an observation dict from VecEnv (-> (E, A, 6)) or "
         "MultiArmEnv (-> (A, 6)), or observations (..., S, 107) and lengths.");
}

}  // namespace

void init_learn(py::module_& m) {
  m.attr("INPUT_FEATURES") = features::names(features::kAll);
  // A mixture head's logit = MIXTURE_LOGIT_SCALE * tanh(output) (learn/policy.hpp).
  m.attr("MIXTURE_LOGIT_SCALE") = kMixtureLogitScale;
  py::class_<PyReplayBuffer> py_replay_buffer(m, "ReplayBuffer",
                             "Transitions of variable-length neighbour sequences kept in C++ without padding; "
                             "the oldest are evicted when full.");
  define_replay_buffer_storage(py_replay_buffer);
  define_replay_buffer_sampling(py_replay_buffer);

  py::class_<Policy> policy(m, "Policy",
                     "The decentralized policy's forward pass in Eigen (no libtorch), batched over every arm "
                     "of every env: LSTM over each arm's neighbour sequence, then an MLP with tanh layers.");
  define_policy_construction(policy);
  define_policy_inference(policy);
}

}  // namespace armada::bindings
