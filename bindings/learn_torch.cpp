// armada._learn: the libtorch kernels (a separate extension module, so importing armada never
// loads libtorch). For now the actor network, built from a policy's arrays, for checking the
// Eigen forward pass against libtorch and timing both.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "armada/learn/networks.hpp"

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

// The actor with the weights of PyTorch-named arrays (armada.Policy.arrays()).
class TorchActor {
 public:
  explicit TorchActor(const py::dict& arrays) {
    torch::Tensor ih = tensor_of(arrays["lstm.weight_ih_l0"]);
    const int hidden = static_cast<int>(ih.size(0) / 4), input = static_cast<int>(ih.size(1));
    std::vector<int> widths;
    for (int k = 0; arrays.contains("mlp." + std::to_string(k) + ".weight"); ++k) {
      widths.push_back(static_cast<int>(tensor_of(arrays[("mlp." + std::to_string(k) + ".weight").c_str()]).size(0)));
    }
    actor_ = armada::Actor(input, hidden, widths);
    torch::NoGradGuard no_grad;
    for (auto& p : actor_->named_parameters()) {
      const std::string key = p.key();
      if (!arrays.contains(key)) throw py::value_error("missing array '" + key + "'");
      torch::Tensor v = tensor_of(arrays[key.c_str()]);
      if (v.sizes() != p.value().sizes()) throw py::value_error("wrong shape for '" + key + "'");
      p.value().copy_(v);
    }
    actor_->eval();
  }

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

}  // namespace

PYBIND11_MODULE(_learn, m) {
  m.doc() = "armada learning kernels (libtorch): the actor network; SAC kernels follow.";
  py::class_<TorchActor>(m, "TorchActor", "The actor network in libtorch, from a policy's arrays.")
      .def(py::init<const py::dict&>(), py::arg("arrays"))
      .def("forward", &TorchActor::forward, py::arg("sequences"), py::arg("lengths"),
           "Outputs (N, 12) for sequences (N, S, 107) with lengths (N,) >= 1 (packed LSTM).");
  m.def("set_num_threads", [](int n) { torch::set_num_threads(n); }, py::arg("threads"),
        "Sets libtorch's intra-op thread count.");
  m.def("torch_version", [] { return std::string(TORCH_VERSION); });
}
