// The input feature bits of a policy in its PyTorch-named arrays (the "features" entry) and the
// Gaussians of its action head (the "components" entry), shared
// by armada._core (Policy.arrays / from_arrays) and armada._learn (TorchActor, the learners'
// arrays), so both modules read and write the same entry.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>

namespace armada::bindings {

/// The "features" entry of `arrays` (0 when absent); ValueError unless it holds one integer >= 0.
inline std::uint32_t feature_bits_of(const pybind11::dict& arrays) {
  namespace py = pybind11;
  if (!arrays.contains("features")) return 0;
  auto f = py::array_t<std::int64_t, py::array::forcecast>::ensure(arrays["features"]);
  if (!f || f.size() != 1 || f.data()[0] < 0) throw py::value_error("expected 'features' to hold one feature-bit integer");
  return static_cast<std::uint32_t>(f.data()[0]);
}

/// Feature bits as the one-element array stored under "features".
inline pybind11::array_t<std::int64_t> feature_bits_array(std::uint32_t bits) {
  pybind11::array_t<std::int64_t> out(1);
  out.mutable_data()[0] = static_cast<std::int64_t>(bits);
  return out;
}

/// The "components" entry of `arrays` (the Gaussians of the action head; 1 when absent);
/// ValueError unless it holds one integer >= 1.
inline int components_of(const pybind11::dict& arrays) {
  namespace py = pybind11;
  if (!arrays.contains("components")) return 1;
  auto c = py::array_t<std::int64_t, py::array::forcecast>::ensure(arrays["components"]);
  if (!c || c.size() != 1 || c.data()[0] < 1 || c.data()[0] > 1 << 20) {
    throw py::value_error("expected 'components' to hold one integer >= 1");
  }
  return static_cast<int>(c.data()[0]);
}

/// The head's components as the one-element array stored under "components".
inline pybind11::array_t<std::int64_t> components_array(int components) {
  pybind11::array_t<std::int64_t> out(1);
  out.mutable_data()[0] = static_cast<std::int64_t>(components);
  return out;
}

}  // namespace armada::bindings
