// Bindings of armada/task: the task sampler (batched, GIL released) and the difficulty measure.
#include <pybind11/stl.h>

#include "armada/task/task_sampler.hpp"
#include "common.hpp"

namespace armada::bindings {

py::dict task_arrays(const std::vector<Task>& tasks) {
  py::ssize_t total = 0;
  for (const auto& t : tasks) total += static_cast<py::ssize_t>(t.base_poses.size());
  const py::ssize_t n = static_cast<py::ssize_t>(tasks.size());
  py::array_t<std::uint8_t> arms(n);
  py::array_t<bool> valid(n);
  py::array_t<double> speed(n), difficulty(n), bases({total, py::ssize_t{7}}), start({total, py::ssize_t{6}}),
      goal({total, py::ssize_t{6}}), goal_end({total, py::ssize_t{6}}), targets({total, py::ssize_t{7}});
  py::ssize_t row = 0;
  for (py::ssize_t i = 0; i < n; ++i) {
    const Task& t = tasks[i];
    arms.mutable_data()[i] = static_cast<std::uint8_t>(t.base_poses.size());
    valid.mutable_data()[i] = t.valid;
    speed.mutable_data()[i] = t.speed;
    difficulty.mutable_data()[i] = t.difficulty;
    for (size_t a = 0; a < t.base_poses.size(); ++a, ++row) {
      for (int k = 0; k < 7; ++k) {
        bases.mutable_at(row, k) = t.base_poses[a][k];
        targets.mutable_at(row, k) = t.target_poses[a][k];
      }
      for (int k = 0; k < kDof; ++k) {
        start.mutable_at(row, k) = t.start(a, k);
        goal.mutable_at(row, k) = t.goal(a, k);
        goal_end.mutable_at(row, k) = t.goal_end(a, k);
      }
    }
  }
  py::dict out;
  out["arm_counts"] = arms;
  out["valid"] = valid;
  out["speed"] = speed;
  out["difficulty"] = difficulty;
  out["base_poses"] = bases;
  out["start"] = start;
  out["goal"] = goal;
  out["goal_end"] = goal_end;
  out["target_poses"] = targets;
  return out;
}

void init_task(py::module_& m) {
  py::class_<TaskSamplerOptions>(m, "TaskSamplerOptions", "Options of the task sampler (paper section 4.1).")
      .def(py::init<>())
      .def_readwrite("base_step", &TaskSamplerOptions::base_step, "Random-walk step bound (m).")
      .def_readwrite("min_base_distance", &TaskSamplerOptions::min_base_distance, "Minimum base spacing (m).")
      .def_readwrite("workspace_radius", &TaskSamplerOptions::workspace_radius, "Workspace radius (m).")
      .def_readwrite("min_speed", &TaskSamplerOptions::min_speed, "Slowest dynamic target (m/s).")
      .def_readwrite("max_speed", &TaskSamplerOptions::max_speed, "Fastest dynamic target (m/s).")
      .def_readwrite("attempts_per_layout", &TaskSamplerOptions::attempts_per_layout,
                     "Configuration sets tried per layout.")
      .def_readwrite("max_layouts", &TaskSamplerOptions::max_layouts, "Layouts tried per task.")
      .def_readwrite("difficulty_grid", &TaskSamplerOptions::difficulty_grid,
                     "Grid points per axis of the difficulty integration.")
      .def_readwrite("ik_iterations", &TaskSamplerOptions::ik_iterations, "IK iterations per target point.")
      .def_readwrite("ik_seed_spread", &TaskSamplerOptions::ik_seed_spread,
                     "Each IK starts from home + U(-s, s) rad per joint (0: at home, the original's; larger: "
                     "other IK branches of the same target points).")
      .def_readwrite("layout", &TaskSamplerOptions::layout,
                     "How bases are placed: 'random' (the paper's random walk) or a workcell: 'line', 'rows' "
                     "(facing rows), 'grid' or 'ring'.")
      .def_readwrite("spacing", &TaskSamplerOptions::spacing,
                     "Workcells: distance between neighbouring bases (m), at least min_base_distance.")
      .def_readwrite("rows", &TaskSamplerOptions::rows, "Workcells: rows of bases (0: the layout's default).")
      .def_readwrite("columns", &TaskSamplerOptions::columns, "Workcells: bases per row (0: as the arms need).")
      .def_readwrite("shared_targets", &TaskSamplerOptions::shared_targets,
                     "Workcells: start and target points lie in a neighbour's workspace too (the shared space).")
      .def("__repr__", [](const TaskSamplerOptions& o) {
        return "TaskSamplerOptions(layout='" + o.layout + "', spacing=" + std::to_string(o.spacing) + ", rows=" +
               std::to_string(o.rows) + ", columns=" + std::to_string(o.columns) + ")";
      });

  m.def("workcell_layout", [](int num_arms, const TaskSamplerOptions& options) {
    const std::vector<Pose> poses = workcell_layout(num_arms, options);
    py::array_t<double> out({static_cast<py::ssize_t>(poses.size()), static_cast<py::ssize_t>(7)});
    for (size_t i = 0; i < poses.size(); ++i) {
      for (int k = 0; k < 7; ++k) out.mutable_at(i, k) = poses[i][k];
    }
    return out;
  }, py::arg("num_arms"), py::arg("options"),
     "A workcell's base poses (n, 7) for options.layout 'line', 'rows', 'grid' or 'ring' (centred on the origin); "
     "ValueError says why a layout cannot hold the arms.");
  m.def("check_layout", &check_layout, py::arg("num_arms"), py::arg("options"),
        "Raises ValueError saying why options' layout cannot hold num_arms arms (before any sampling).");

  m.def("layout_difficulty", [](const py::object& poses, double radius, int grid) {
    const auto p = base_poses(poses);
    if (!(radius > 0)) throw py::value_error("expected a positive radius");
    py::gil_scoped_release release;
    return layout_difficulty(p, radius, grid);
  }, py::arg("base_poses"), py::arg("radius") = 0.85, py::arg("grid") = 40,
     "Max over arms of the fraction of its upper workspace hemisphere inside other arms' spheres.");

  m.def("sample_tasks", [](std::uint64_t first, std::uint64_t count, int arms_min, int arms_max, bool dynamic,
                           std::uint64_t seed, int threads, const TaskSamplerOptions& options) {
    std::vector<Task> tasks;
    {
      py::gil_scoped_release release;
      tasks = sample_tasks(ArmModel::ur5(), first, count, arms_min, arms_max, dynamic, seed, threads, options);
    }
    return task_arrays(tasks);
  }, py::arg("first"), py::arg("count"), py::arg("arms_min"), py::arg("arms_max"), py::arg("dynamic"),
     py::arg("seed"), py::arg("threads") = 0, py::arg("options") = TaskSamplerOptions{},
     "Samples tasks first..first+count-1 of a data set (UR5 arms) as flat arrays; task i depends "
     "only on (seed, i). Invalid tasks (sampling gave up) have no arms.");
}

}  // namespace armada::bindings
