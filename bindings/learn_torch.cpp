// armada._learn: the libtorch kernels (a separate extension module, so importing armada never
// loads libtorch). For now the actor network, built from a policy's arrays, for checking the
// Eigen forward pass against libtorch and timing both.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>

#include "armada/learn/features.hpp"
#include "armada/learn/networks.hpp"
#include "armada/learn/policy.hpp"
#include "armada/learn/sac.hpp"
#include "feature_arrays.hpp"

namespace py = pybind11;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;

torch::Tensor tensor_of(const py::handle& obj) {
  FloatArray a = FloatArray::ensure(obj);
  if (!a) throw py::value_error("expected a float array");
  std::vector<int64_t> shape(a.shape(), a.shape() + a.ndim());
  return torch::from_blob(const_cast<float*>(a.data()), shape, torch::kFloat32).clone();
}

// An actor with the architecture and weights of PyTorch-named arrays (armada.Policy.arrays()).
armada::Actor actor_from_arrays(const py::dict& arrays) {
  if (!arrays.contains("lstm.weight_ih_l0")) throw py::value_error("missing array 'lstm.weight_ih_l0'");
  torch::Tensor ih = tensor_of(arrays["lstm.weight_ih_l0"]);
  if (ih.dim() != 2) throw py::value_error("'lstm.weight_ih_l0' must be a matrix");
  const int hidden = static_cast<int>(ih.size(0) / 4), input = static_cast<int>(ih.size(1));
  std::vector<int> widths;
  for (int k = 0; arrays.contains("mlp." + std::to_string(k) + ".weight"); ++k) {
    widths.push_back(static_cast<int>(tensor_of(arrays[("mlp." + std::to_string(k) + ".weight").c_str()]).size(0)));
  }
  if (widths.empty()) throw py::value_error("missing array 'mlp.0.weight'");
  const std::uint32_t features = armada::bindings::feature_bits_of(arrays);
  const int element = input - armada::features::extra_size(features);
  if (element < 107) throw py::value_error("'lstm.weight_ih_l0' is too narrow for 107 floats plus the features");
  armada::Actor actor(element, hidden, widths, features);
  torch::NoGradGuard no_grad;
  for (auto& p : actor->named_parameters()) {
    const std::string key = p.key();
    if (!arrays.contains(key)) throw py::value_error("missing array '" + key + "'");
    torch::Tensor v = tensor_of(arrays[key.c_str()]);
    if (v.sizes() != p.value().sizes()) throw py::value_error("wrong shape for '" + key + "'");
    p.value().copy_(v);
  }
  return actor;
}

// The output count of the arrays' last MLP layer.
int last_width(const py::dict& arrays) {
  int k = 0;
  while (arrays.contains("mlp." + std::to_string(k + 1) + ".weight")) ++k;
  return static_cast<int>(tensor_of(arrays[("mlp." + std::to_string(k) + ".weight").c_str()]).size(0));
}

// The actor with the weights of PyTorch-named arrays, for checking the Eigen forward pass.
class TorchActor {
 public:
  explicit TorchActor(const py::dict& arrays) : actor_(actor_from_arrays(arrays)) { actor_->eval(); }

  py::array_t<float> forward(const py::object& sequences, const py::object& lengths) {
    FloatArray s = FloatArray::ensure(sequences);
    IntArray l = IntArray::ensure(lengths);
    if (!s || s.ndim() != 3 || !l || l.ndim() != 1 || l.shape(0) != s.shape(0)) {
      throw py::value_error("expected sequences (N, S, 107) and lengths (N,)");
    }
    for (py::ssize_t i = 0; i < l.shape(0); ++i) {
      if (l.data()[i] < 1 || l.data()[i] > s.shape(1)) throw py::value_error("expected lengths in [1, S]");
    }
    torch::Tensor out;
    {
      py::gil_scoped_release release;
      torch::NoGradGuard no_grad;
      auto seq = torch::from_blob(const_cast<float*>(s.data()), {s.shape(0), s.shape(1), s.shape(2)}, torch::kFloat32);
      auto len = torch::from_blob(const_cast<std::int32_t*>(l.data()), {l.shape(0)}, torch::kInt32);
      out = actor_->forward(seq, len).contiguous();
    }
    py::array_t<float> result({out.size(0), out.size(1)});
    std::memcpy(result.mutable_data(), out.data_ptr<float>(), sizeof(float) * out.numel());
    return result;
  }

 private:
  armada::Actor actor_{nullptr};
};

torch::Tensor float_tensor(const py::dict& d, const char* key, int ndim) {
  if (!d.contains(key)) throw py::value_error(std::string("expected the key '") + key + "'");
  FloatArray a = FloatArray::ensure(d[key]);
  if (!a || a.ndim() != ndim) throw py::value_error(std::string("expected '") + key + "' with " + std::to_string(ndim) + " dims");
  return tensor_of(a);
}

torch::Tensor int_tensor(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw py::value_error(std::string("expected the key '") + key + "'");
  IntArray a = IntArray::ensure(d[key]);
  if (!a || a.ndim() != 1) throw py::value_error(std::string("expected '") + key + "' as a 1-d int array");
  return torch::from_blob(const_cast<std::int32_t*>(a.data()), {a.shape(0)}, torch::kInt32).clone();
}

// The actor's parameters by name, and its input feature bits under "features".
py::dict named_arrays(armada::ActorImpl& module, int components = 1) {
  py::dict d;
  d["features"] = armada::bindings::feature_bits_array(module.encoder->features);
  d["components"] = armada::bindings::components_array(components);
  for (const auto& p : module.named_parameters()) {
    torch::Tensor v = p.value().detach().contiguous();
    std::vector<py::ssize_t> shape(v.sizes().begin(), v.sizes().end());
    py::array_t<float> out(shape);
    std::memcpy(out.mutable_data(), v.data_ptr<float>(), sizeof(float) * v.numel());
    d[p.key().c_str()] = out;
  }
  return d;
}

// Behaviour cloning of the actor's action mean (paper's "No RL (BC)" baseline and SAC's
// optional warm start): mean-squared error to the expert's (clipped) actions, Adam. With a
// mixture head (components > 1): the negative log-likelihood of the actions under the mixture.
class BehaviourCloning {
 public:
  BehaviourCloning(int hidden, const std::vector<int>& widths, double lr, std::uint64_t seed,
                   const std::vector<std::string>& feature_names, int components, double min_variance,
                   double max_variance)
      : components_(components), min_variance_(min_variance), max_variance_(max_variance) {
    if (hidden < 1 || widths.empty()) throw py::value_error("expected hidden >= 1 and at least one MLP width");
    for (int w : widths) {
      if (w < 1) throw py::value_error("expected positive MLP widths");
    }
    const int outputs = armada::PolicyWeights::head_outputs(components);  // throws for a bad component count
    if (components > 1 && widths.back() != outputs) {
      throw py::value_error("a mixture head of " + std::to_string(components) + " components needs " +
                            std::to_string(outputs) + " outputs (the last width), got " + std::to_string(widths.back()));
    }
    if (components == 1 && widths.back() < 6) throw py::value_error("expected at least 6 outputs (the action mean)");
    if (components > 1 && !(min_variance > 0 && max_variance >= min_variance)) {
      throw py::value_error("expected 0 < min_variance <= max_variance");
    }
    torch::manual_seed(seed);
    actor_ = armada::Actor(107, hidden, widths, armada::features::parse(feature_names));
    optimizer_ = std::make_unique<torch::optim::Adam>(actor_->parameters(), torch::optim::AdamOptions(lr));
  }

  // Warm start: the architecture and weights of a policy's arrays (its head's component count among them).
  BehaviourCloning(const py::dict& arrays, double lr, double min_variance, double max_variance)
      : components_(armada::bindings::components_of(arrays)), min_variance_(min_variance),
        max_variance_(max_variance) {
    if (components_ > 1 && !(min_variance > 0 && max_variance >= min_variance)) {
      throw py::value_error("expected 0 < min_variance <= max_variance");
    }
    actor_ = actor_from_arrays(arrays);
    const int outputs = last_width(arrays);
    if (components_ > 1 && outputs != armada::PolicyWeights::head_outputs(components_)) {
      throw py::value_error("the arrays' head has " + std::to_string(outputs) + " outputs, not the " +
                            std::to_string(armada::PolicyWeights::head_outputs(components_)) + " of " +
                            std::to_string(components_) + " components");
    }
    optimizer_ = std::make_unique<torch::optim::Adam>(actor_->parameters(), torch::optim::AdamOptions(lr));
  }

  double update(const py::object& sequences, const py::object& lengths, const py::object& actions) {
    FloatArray s = FloatArray::ensure(sequences), a = FloatArray::ensure(actions);
    IntArray l = IntArray::ensure(lengths);
    if (!s || s.ndim() != 3 || !l || l.size() != s.shape(0) || !a || a.ndim() != 2 || a.shape(0) != s.shape(0) ||
        a.shape(1) != 6) {
      throw py::value_error("expected sequences (B, S, 107), lengths (B,) and actions (B, 6)");
    }
    py::gil_scoped_release release;
    actor_->train();
    auto seq = torch::from_blob(const_cast<float*>(s.data()), {s.shape(0), s.shape(1), s.shape(2)}, torch::kFloat32);
    auto len = torch::from_blob(const_cast<std::int32_t*>(l.data()), {l.shape(0)}, torch::kInt32);
    auto target = torch::from_blob(const_cast<float*>(a.data()), {a.shape(0), 6}, torch::kFloat32).clamp(-1, 1);
    auto out = actor_->forward(seq, len);
    auto loss = components_ > 1 ? armada::mixture_nll(out, target, components_, min_variance_, max_variance_)
                                : torch::mse_loss(out.slice(1, 0, 6), target);
    optimizer_->zero_grad();
    loss.backward();
    optimizer_->step();
    return loss.item<double>();
  }

  py::dict arrays() { return named_arrays(*actor_, components_); }

 private:
  int components_ = 1;
  double min_variance_ = 0, max_variance_ = 0;
  armada::Actor actor_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
};

void define_sac_updates(py::class_<armada::Sac>& c) {
  c
      .def(py::init<const armada::SacOptions&>(), py::arg("options") = armada::SacOptions{})
      .def("update", [](armada::Sac& sac, const py::dict& b, bool update_actor) {
        auto obs = float_tensor(b, "obs", 3), next = float_tensor(b, "next_obs", 3);
        auto len = int_tensor(b, "length"), next_len = int_tensor(b, "next_length");
        auto actions = float_tensor(b, "actions", 2), rewards = float_tensor(b, "rewards", 1);
        auto terminal = float_tensor(b, "terminal", 1);
        torch::Tensor demo = b.contains("demonstration") ? float_tensor(b, "demonstration", 1) : torch::Tensor();
        const int64_t B = obs.size(0);
        if (len.size(0) != B || next.size(0) != B || next_len.size(0) != B || actions.size(0) != B ||
            actions.size(1) != 6 || rewards.size(0) != B || terminal.size(0) != B || (demo.defined() && demo.size(0) != B)) {
          throw py::value_error("expected every array of the batch to have the same first dimension and actions (B, 6)");
        }
        armada::SacStats s;
        {
          py::gil_scoped_release release;
          s = sac.update(obs, len, actions, rewards, next, next_len, terminal, demo, update_actor);
        }
        py::dict out;
        out["critic_loss"] = s.critic_loss;
        out["actor_loss"] = s.actor_loss;
        out["q_mean"] = s.q_mean;
        out["log_prob"] = s.log_prob;
        out["bc_loss"] = s.bc_loss;
        return out;
      }, py::arg("batch"), py::arg("update_actor") = true,
         "One update on a ReplayBuffer.sample() batch (an optional 'demonstration' (B,) flag array feeds the "
         "bc_weight term); with update_actor False only the critics learn. Returns the batch's statistics.")
      .def("bc_update", [](armada::Sac& sac, const py::dict& b) {
        auto obs = float_tensor(b, "obs", 3), actions = float_tensor(b, "actions", 2);
        auto len = int_tensor(b, "length");
        if (len.size(0) != obs.size(0) || actions.size(0) != obs.size(0) || actions.size(1) != 6) {
          throw py::value_error("expected obs (B, S, 107), length (B,) and actions (B, 6)");
        }
        py::gil_scoped_release release;
        return sac.bc_update(obs, len, actions);
      }, py::arg("batch"), "One behaviour-cloning step of the actor on a batch's obs and actions; returns the loss.")
      .def("set_actor_learning_rate", &armada::Sac::set_actor_learning_rate, py::arg("lr"),
           "Sets the actor optimiser's learning rate.")
      .def("save", [](const armada::Sac& sac, const std::string& path) {
        py::gil_scoped_release release;
        sac.save(path);
      }, py::arg("path"), "Writes networks, targets, optimiser states and the update count (atomically).")
      .def("load", [](armada::Sac& sac, const std::string& path) {
        py::gil_scoped_release release;
        sac.load(path);
      }, py::arg("path"), "Restores a save(); the options must give networks of the same sizes.")
      .def("actor_arrays", [](armada::Sac& sac) { return named_arrays(*sac.actor(), sac.options().components); },
           "The actor's weights (armada.Policy.from_arrays names).")
      .def_property_readonly("updates", &armada::Sac::updates);
}

}  // namespace

PYBIND11_MODULE(_learn, m) {
  m.doc() = "armada learning kernels (libtorch): the actor network; SAC kernels follow.";
  py::class_<TorchActor>(m, "TorchActor", "The actor network in libtorch, from a policy's arrays.")
      .def(py::init<const py::dict&>(), py::arg("arrays"))
      .def("forward", &TorchActor::forward, py::arg("sequences"), py::arg("lengths"),
           "Outputs (N, 12) for sequences (N, S, 107) with lengths (N,) >= 1 (packed LSTM).");
  py::class_<BehaviourCloning>(m, "BehaviourCloning",
                               "Behaviour cloning of the actor: MSE of its action mean to expert actions, or "
                               "with a mixture head the actions' negative log-likelihood; Adam.")
      .def(py::init<int, const std::vector<int>&, double, std::uint64_t, const std::vector<std::string>&, int,
                    double, double>(),
           py::arg("hidden") = 256, py::arg("widths") = std::vector<int>{128, 64, 12}, py::arg("lr") = 1e-3,
           py::arg("seed") = 0, py::arg("features") = std::vector<std::string>{}, py::arg("components") = 1,
           py::arg("min_variance") = 1e-4, py::arg("max_variance") = 0.1,
           "``features`` names the input features the network derives from each element (armada.INPUT_FEATURES). "
           "``components`` > 1 makes the head a mixture of that many Gaussians (the last width must then be "
           "13 * components), fitted by likelihood with variances in [min_variance, max_variance].")
      .def_static("from_arrays", [](const py::dict& arrays, double lr, double min_variance, double max_variance) {
             return std::make_unique<BehaviourCloning>(arrays, lr, min_variance, max_variance);
           }, py::arg("arrays"), py::arg("lr") = 1e-3, py::arg("min_variance") = 1e-4, py::arg("max_variance") = 0.1,
           "A cloner that starts from a policy's network (armada.Policy.arrays()): its architecture, input "
           "features, head and weights; Adam starts afresh.")
      .def("update", &BehaviourCloning::update, py::arg("sequences"), py::arg("lengths"), py::arg("actions"),
           "One gradient step on a batch; returns the loss (MSE, or the mixture's mean negative log-likelihood).")
      .def("arrays", &BehaviourCloning::arrays, "The actor's weights (armada.Policy.from_arrays names).");
  py::class_<armada::SacOptions>(m, "SacOptions", "Options of the SAC learner (defaults: the paper's).")
      .def(py::init<>())
      .def_readwrite("hidden", &armada::SacOptions::hidden)
      .def_readwrite("actor_widths", &armada::SacOptions::actor_widths)
      .def_readwrite("critic_widths", &armada::SacOptions::critic_widths)
      .def_readwrite("critic_layer_norm", &armada::SacOptions::critic_layer_norm)
      .def_readwrite("actor_lr", &armada::SacOptions::actor_lr)
      .def_readwrite("critic_lr", &armada::SacOptions::critic_lr)
      .def_readwrite("gamma", &armada::SacOptions::gamma)
      .def_readwrite("tau", &armada::SacOptions::tau)
      .def_readwrite("alpha", &armada::SacOptions::alpha)
      .def_readwrite("min_variance", &armada::SacOptions::min_variance)
      .def_readwrite("max_variance", &armada::SacOptions::max_variance)
      .def_readwrite("components", &armada::SacOptions::components,
                     "Gaussians in the actor's head (1: the paper's; K > 1: a mixture, whose last actor width is 13 K).")
      .def_readwrite("bc_weight", &armada::SacOptions::bc_weight)
      .def_readwrite("bc_normalize_q", &armada::SacOptions::bc_normalize_q)
      .def_property("features",
                    [](const armada::SacOptions& o) { return armada::features::names(o.features); },
                    [](armada::SacOptions& o, const std::vector<std::string>& names) { o.features = armada::features::parse(names); },
                    "Names of the input features of the actor and the critics (armada.INPUT_FEATURES).")
      .def_readwrite("seed", &armada::SacOptions::seed);
  py::class_<armada::Sac> sac(m, "Sac", "The SAC learner: actor, twin critics with Polyak targets, Adam.");
  define_sac_updates(sac);
  m.def("set_num_threads", [](int n) { torch::set_num_threads(n); }, py::arg("threads"),
        "Sets libtorch's intra-op thread count.");
  m.def("torch_version", [] { return std::string(TORCH_VERSION); });
}
