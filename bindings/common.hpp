// Shape and value checks shared by the binding files: bad input raises ValueError naming the
// expected shape before any C++ work runs.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "armada/collision/team.hpp"
#include "armada/task/task_sampler.hpp"

namespace armada::bindings {

namespace py = pybind11;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;

inline std::string shape_string(const py::array& a) {
  if (!a) return "something that is not an array of numbers";  // a failed ensure()
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

/// Converts to a C-contiguous double array and checks that every value is finite.
inline DoubleArray finite_array(const py::handle& obj, const char* name) {
  DoubleArray a;
  try {
    a = DoubleArray::ensure(obj);
  } catch (const py::error_already_set&) {
    a = DoubleArray();
  }
  if (!a) throw py::value_error(std::string("expected ") + name + " to be an array of numbers");
  const double* p = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(p[i])) throw py::value_error(std::string("expected finite values in ") + name + ", got NaN or inf");
  }
  return a;
}

[[noreturn]] inline void bad_shape(const char* name, const std::string& expected, const py::array& a) {
  throw py::value_error(std::string("expected ") + name + " of shape " + expected + ", got " + shape_string(a));
}

/// The optional base pose argument (None: identity).
inline Transform base_transform(const py::object& base_pose) {
  if (base_pose.is_none()) return Transform::identity();
  DoubleArray a = finite_array(base_pose, "base_pose");
  if (a.ndim() != 1 || a.shape(0) != 7) bad_shape("base_pose", "(7,) [x, y, z, qx, qy, qz, qw]", a);
  return pose_to_transform(Eigen::Map<const Pose>(a.data()));
}

/// Reads base poses (n, 7).
inline std::vector<Pose> base_poses(const py::object& obj) {
  DoubleArray a = finite_array(obj, "base_poses");
  if (a.ndim() != 2 || a.shape(1) != 7) bad_shape("base_poses", "(n, 7)", a);
  if (a.shape(0) < 1) throw py::value_error("expected at least 1 arm in base_poses, got 0");
  std::vector<Pose> poses(a.shape(0));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) poses[i] = Eigen::Map<const Pose>(a.data() + 7 * i);
  return poses;
}

/// Tasks as the flat arrays of armada.TaskSet (arm_counts, valid, speed, difficulty, and per arm
/// base_poses, start, goal, goal_end, target_poses); defined in task.cpp.
py::dict task_arrays(const std::vector<Task>& tasks);

}  // namespace armada::bindings
