// Python classes of option structs that list their fields once (a static visit_fields(v) calling
// v(name, member pointer, description) per option): every attribute with its description,
// fields(), defaults(), to_dict(), from_dict() (checked: unknown names and wrong types raise
// ValueError naming them), ==, repr and pickling, all generated from that one list.
#pragma once

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <type_traits>
#include <vector>

namespace armada::bindings {

namespace py = pybind11;

namespace options_detail {

// `value` as the field's type T (double, int, bool, std::string or std::vector<double>);
// ValueError naming `what` and the field otherwise. Numbers may come as numeric strings (YAML 1.1
// reads 1e-3 as one); booleans are not numbers.
template <typename T>
T field_value(const py::handle& value, const std::string& what, const char* name) {
  const auto fail = [&](const char* expected) {
    throw py::value_error("expected " + what + " " + name + " to be " + expected + ", got " +
                          py::repr(value).cast<std::string>());
  };
  if constexpr (std::is_same_v<T, std::string>) {
    if (!py::isinstance<py::str>(value)) fail("a string");
    return value.cast<std::string>();
  } else if constexpr (std::is_same_v<T, bool>) {
    if (!py::isinstance<py::bool_>(value)) fail("true or false");
    return value.cast<bool>();
  } else if constexpr (std::is_same_v<T, std::vector<double>>) {
    if (py::isinstance<py::str>(value) || !py::isinstance<py::sequence>(value)) fail("a list of numbers");
    std::vector<double> out;
    for (const py::handle item : value) out.push_back(field_value<double>(item, what, name));
    return out;
  } else {
    static_assert(std::is_arithmetic_v<T>, "field types: arithmetic, bool, std::string, std::vector<double>");
    if (py::isinstance<py::bool_>(value)) fail("a number");
    try {
      const py::object number = py::module_::import("builtins").attr("float")(value);
      const double x = number.cast<double>();
      if constexpr (std::is_integral_v<T>) {
        if (x != static_cast<double>(static_cast<T>(x))) fail("a whole number");
      }
      return static_cast<T>(x);
    } catch (const py::error_already_set&) {
      fail("a number");
    }
  }
  return T{};
}

}  // namespace options_detail

/// Binds the option struct T as `name` in `m` from T::visit_fields; `what` names an option in
/// messages ("safety filter option"). Returns the class for further methods.
template <typename T>
py::class_<T> bind_options(py::module_& m, const char* name, const char* doc, const std::string& what) {
  py::class_<T> cls(m, name, doc);
  cls.def(py::init<>());
  T::visit_fields([&](const char* field, auto member, const char* description) {
    cls.def_readwrite(field, member, description);
  });
  cls.def_static(
      "fields",
      [] {
        py::list out;
        T::visit_fields([&](const char* field, auto, const char* description) {
          out.append(py::make_tuple(field, description));
        });
        return out;
      },
      "[(name, description)] of every option, in order: the one list of their names and meanings.");
  const auto to_dict = [](const T& o) {
    py::dict d;
    T::visit_fields([&](const char* field, auto member, const char*) { d[field] = py::cast(o.*member); });
    return d;
  };
  const auto from_dict = [what](const py::dict& d) {
    T o;
    std::vector<std::string> names;
    T::visit_fields([&](const char* field, auto member, const char*) {
      names.emplace_back(field);
      if (d.contains(field)) {
        using V = std::remove_reference_t<decltype(o.*member)>;
        o.*member = options_detail::field_value<V>(d[field], what, field);
      }
    });
    for (const auto& kv : d) {
      const std::string key = py::str(kv.first);
      bool known = false;
      for (const auto& n : names) known = known || n == key;
      if (!known) {
        std::string list;
        for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
        throw py::value_error("unknown " + what + " '" + key + "' (expected one of: " + list + ")");
      }
    }
    o.validate();
    return o;
  };
  cls.def("to_dict", to_dict, "Every option by name, as plain data.");
  cls.def_static("from_dict", from_dict, py::arg("options"),
                 "Options from a dict of some of them (the rest at their defaults), validated: ValueError names "
                 "an unknown option, a value of the wrong type or the first out of range.");
  cls.def_static("defaults", [to_dict] { return to_dict(T{}); }, "Every option's default, by name.");
  cls.def("__eq__", [](const T& a, const T& b) { return a == b; }, py::is_operator());
  cls.def("__ne__", [](const T& a, const T& b) { return a != b; }, py::is_operator());
  cls.attr("__hash__") = py::none();
  cls.def("__repr__", [name, to_dict](const T& o) {
    std::string out = std::string(name) + "(";
    bool first = true;
    for (const auto& kv : to_dict(o)) {
      const std::string key = py::str(kv.first);
      const std::string value = py::repr(kv.second);
      out += (first ? "" : ", ") + key + "=" + value;
      first = false;
    }
    return out + ")";
  });
  cls.def(py::pickle([to_dict](const T& o) { return to_dict(o); }, from_dict));
  cls.def("__copy__", [](const T& o) { return T(o); });
  cls.def("__deepcopy__", [](const T& o, const py::dict&) { return T(o); }, py::arg("memo"));
  return cls;
}

}  // namespace armada::bindings
