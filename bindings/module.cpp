// armada._core: the libtorch-free extension (robot, collision, tasks, env, baselines).
#include <pybind11/pybind11.h>

namespace armada::bindings {
void init_robot(pybind11::module_& m);
void init_collision(pybind11::module_& m);
void init_task(pybind11::module_& m);
void init_env(pybind11::module_& m);
void init_planning(pybind11::module_& m);
void init_learn(pybind11::module_& m);
}  // namespace armada::bindings

PYBIND11_MODULE(_core, m) {
  m.doc() = "armada C++ core: UR5 kinematics, capsule collision model, multi-arm collision checking, task sampling, batched multi-arm env, BiRRT expert, policy inference (Eigen).";
  armada::bindings::init_robot(m);
  armada::bindings::init_collision(m);
  armada::bindings::init_task(m);
  armada::bindings::init_env(m);
  armada::bindings::init_planning(m);
  armada::bindings::init_learn(m);
}
