// Bindings of armada/planning: the BiRRT expert (native and OMPL), the path -> action
// conversion, the Jacobian baseline with homing, and the safety filter. Planning releases the GIL.
#include <pybind11/stl.h>

#include <algorithm>

#include "armada/env/observation.hpp"
#include "armada/planning/birrt.hpp"
#include "armada/planning/expert.hpp"
#include "armada/planning/expert_actions.hpp"
#include "armada/planning/jacobian_baseline.hpp"
#include "armada/planning/safety_filter.hpp"
#include "common.hpp"
#include "options.hpp"

namespace armada::bindings {

namespace {

// Reads a composite configuration (n, 6) of a team.
TeamConfiguration configuration(const py::object& obj, const char* name, int n) {
  DoubleArray a = finite_array(obj, name);
  if (a.ndim() != 2 || a.shape(0) != n || a.shape(1) != kDof) bad_shape(name, "(" + std::to_string(n) + ", 6)", a);
  return Eigen::Map<const TeamConfiguration>(a.data(), n, kDof);
}

// A path as an array (waypoints, n, 6).
py::array_t<double> path_array(const std::vector<double>& path, int n) {
  const py::ssize_t T = static_cast<py::ssize_t>(path.size() / (n * kDof));
  py::array_t<double> out({T, static_cast<py::ssize_t>(n), py::ssize_t{kDof}});
  std::copy(path.begin(), path.end(), out.mutable_data());
  return out;
}

// Reads a path argument (T, n, 6), T >= 1, as flat waypoints; n is set to its arm count.
std::vector<double> path_argument(const py::object& path, int& n) {
  DoubleArray p = finite_array(path, "path");
  if (p.ndim() != 3 || p.shape(2) != kDof || p.shape(0) < 1) bad_shape("path", "(T, n, 6) with T >= 1", p);
  n = static_cast<int>(p.shape(1));
  return std::vector<double>(p.data(), p.data() + p.size());
}

struct PyPlanResult {
  PlanResult result;
  int num_arms;
};

class PyBiRRT {
 public:
  PyBiRRT(const Team& team, const std::string& backend, const BiRRTOptions& options)
      : planner_(make_birrt(team, options, backend)), arms_(team.size()) {}
  PyPlanResult plan(const py::object& start, const py::object& goal, const py::object& time_limit) {
    const TeamConfiguration s = configuration(start, "start", arms_), g = configuration(goal, "goal", arms_);
    const double limit = time_limit.is_none() ? 0.0 : time_limit.cast<double>();
    PyPlanResult r{{}, arms_};
    py::gil_scoped_release release;
    r.result = planner_->plan(s, g, limit);
    return r;
  }
  const BiRRT& planner() const { return *planner_; }

 private:
  std::unique_ptr<BiRRT> planner_;
  int arms_;
};

// Per-arm observations (..., S, 107) with lengths (...), as the env lays them out: `count` arms
// of `capacity` elements each.
struct ArmObservations {
  FloatArray sequences;
  IntArray lengths;
  int count = 0;
  int capacity = 0;
  // The shape (..., 6) of one action per arm.
  std::vector<py::ssize_t> action_shape() const {
    std::vector<py::ssize_t> shape(sequences.shape(), sequences.shape() + sequences.ndim() - 2);
    shape.push_back(kDof);
    return shape;
  }
};

ArmObservations arm_observations(const py::object& observations, const py::object& lengths) {
  ArmObservations o;
  o.sequences = FloatArray::ensure(observations);
  o.lengths = IntArray::ensure(lengths);
  const FloatArray& seq = o.sequences;
  if (!seq || seq.ndim() < 2 || seq.shape(seq.ndim() - 1) != obs::kElementSize) {
    throw py::value_error("expected observations of shape (..., S, 107)");
  }
  const py::ssize_t S = seq.shape(seq.ndim() - 2);
  py::ssize_t count = 1;
  for (py::ssize_t d = 0; d + 2 < seq.ndim(); ++d) count *= seq.shape(d);
  const IntArray& l = o.lengths;
  if (!l || l.ndim() != seq.ndim() - 2 || !std::equal(l.shape(), l.shape() + l.ndim(), seq.shape())) {
    throw py::value_error("expected lengths of shape observations.shape[:-2]");
  }
  for (py::ssize_t i = 0; i < count; ++i) {
    if (l.data()[i] < 0 || l.data()[i] > S) throw py::value_error("expected lengths in [0, S]");
  }
  o.count = static_cast<int>(count);
  o.capacity = static_cast<int>(S);
  return o;
}

// A copy of `actions` (..., 6), shaped as o's arms; ValueError naming the shape otherwise.
py::array_t<double> arm_actions(const ArmObservations& o, const py::object& actions) {
  DoubleArray a = finite_array(actions, "actions");
  const std::vector<py::ssize_t> shape = o.action_shape();
  if (a.ndim() != static_cast<py::ssize_t>(shape.size()) || !std::equal(shape.begin(), shape.end(), a.shape())) {
    std::string expected = "(";
    for (size_t i = 0; i < shape.size(); ++i) expected += (i ? ", " : "") + std::to_string(shape[i]);
    bad_shape("actions", expected + (shape.size() == 1 ? ",)" : ")"), a);
  }
  py::array_t<double> out(shape);
  std::copy(a.data(), a.data() + a.size(), out.mutable_data());
  return out;
}

// The Jacobian baseline and homing (planning/jacobian_baseline.hpp).
void init_baseline(py::module_& m) {
  py::class_<JacobianBaselineOptions>(m, "JacobianBaselineOptions", "Options of the Jacobian baseline.")
      .def(py::init<>())
      .def_readwrite("gain", &JacobianBaselineOptions::gain, "Multiplier of the least-squares step.")
      .def_readwrite("damping", &JacobianBaselineOptions::damping, "Damping of the least-squares solve.")
      .def_readwrite("max_step", &JacobianBaselineOptions::max_step, "Largest joint step (rad).")
      .def_readwrite("orientation_weight", &JacobianBaselineOptions::orientation_weight,
                     "Weight of orientation error (rad) against position error (m).");

  m.def("jacobian_baseline_actions", [](const py::object& observations, const py::object& lengths,
                                        const JacobianBaselineOptions& options) {
    const ArmObservations o = arm_observations(observations, lengths);
    py::array_t<double> out(o.action_shape());
    {
      py::gil_scoped_release release;
      jacobian_baseline_actions(ArmModel::ur5(), o.sequences.data(), o.lengths.data(), o.count, o.capacity, options,
                                out.mutable_data());
    }
    return out;
  }, py::arg("observations"), py::arg("lengths"), py::arg("options") = JacobianBaselineOptions{},
     "Jacobian-baseline actions (..., 6) from observations (..., S, 107) and lengths (...): each arm "
     "steps toward its own target by damped least squares, ignoring the others.");

  m.def("home_near_targets", [](const py::object& observations, const py::object& lengths, const py::object& actions,
                                double radius, const JacobianBaselineOptions& options) {
    const ArmObservations o = arm_observations(observations, lengths);
    py::array_t<double> out = arm_actions(o, actions);
    int homed = 0;
    {
      py::gil_scoped_release release;
      homed = home_near_targets(ArmModel::ur5(), o.sequences.data(), o.lengths.data(), o.count, o.capacity, radius,
                                options, out.mutable_data());
    }
    return py::make_tuple(out, homed);
  }, py::arg("observations"), py::arg("lengths"), py::arg("actions"), py::arg("radius"),
     py::arg("options") = JacobianBaselineOptions{},
     "(actions (..., 6), arms homed) from observations (..., S, 107), lengths (...) and any planner's actions "
     "(..., 6): the arms whose end effector is less than radius (m) from its target take the Jacobian "
     "baseline's step instead. ValueError for bad shapes or a radius < 0.");
}

// The safety filter (planning/safety_filter.hpp).
void init_safety_filter(py::module_& m) {
  bind_options<SafetyFilterOptions>(m, "SafetyFilterOptions",
                                    "Options of the safety filter (armada.SafetyFilter). Each option's name and "
                                    "meaning are listed once, in C++ (SafetyFilterOptions::visit_fields): fields() "
                                    "gives them, to_dict() / from_dict() convert, from_dict validates.",
                                    "safety filter option")
      .def("validate", &SafetyFilterOptions::validate, "Raises ValueError naming the first option out of range.");

  py::class_<SafetyFilter>(m, "SafetyFilter",
                           "The decentralized safety filter (planning/safety_filter.hpp); armada.SafetyFilter wraps it. "
                           "It holds the checkers of the teams it has seen; not thread-safe.")
      .def(py::init([](const SafetyFilterOptions& options) { return SafetyFilter(ArmModel::ur5(), options); }),
           py::arg("options") = SafetyFilterOptions{}, "A filter for UR5 arms; ValueError for bad options.")
      .def_property_readonly("options", &SafetyFilter::options, "The options (a copy).")
      .def_property_readonly("cached_teams", &SafetyFilter::cached_teams, "Teams whose checkers are held.")
      .def_property_readonly("yields", &SafetyFilter::yields, "Arm actions replaced by a yielding step so far.")
      .def_property_readonly("slides", &SafetyFilter::slides,
                             "Arm actions every factor stopped, replaced by a sliding action that passed, so far.")
      .def("filter", [](SafetyFilter& f, const py::object& observations, const py::object& lengths,
                        const py::object& actions) {
        const ArmObservations o = arm_observations(observations, lengths);
        py::array_t<double> out = arm_actions(o, actions);
        const std::vector<py::ssize_t> shape = o.action_shape();
        py::array_t<double> applied(std::vector<py::ssize_t>(shape.begin(), shape.end() - 1));
        {
          py::gil_scoped_release release;
          f.filter(o.sequences.data(), o.lengths.data(), o.count, o.capacity, out.mutable_data(),
                   applied.mutable_data());
        }
        return py::make_tuple(out, applied);
      }, py::arg("observations"), py::arg("lengths"), py::arg("actions"),
         "(filtered actions (..., 6), applied factors (...)) for observations (..., S, 107), lengths (...) and "
         "actions (..., 6). Each arm, from its own sequence, scales its action by the first factor whose "
         "commanded configuration keeps the clearance from its neighbours at their current joints (or, "
         "failing that, is free of contact), else by 0. ValueError for bad shapes or a base pose that is "
         "not a pose.");
}

// The centralized expert: BiRRT and its options and results.
void init_birrt(py::module_& m) {
  py::class_<BiRRTOptions>(m, "BiRRTOptions", "Options of the BiRRT expert.")
      .def(py::init<>())
      .def_readwrite("max_iterations", &BiRRTOptions::max_iterations, "Random samples before giving up.")
      .def_readwrite("resolution", &BiRRTOptions::resolution, "Edge-check resolution (rad, max-norm).")
      .def_readwrite("range", &BiRRTOptions::range, "Longest extension (rad, Euclidean); 0: OMPL's default.")
      .def_readwrite("try_direct", &BiRRTOptions::try_direct, "Try the straight edge first.")
      .def_readwrite("shortcut", &BiRRTOptions::shortcut, "Shorten found paths by random shortcutting.")
      .def_readwrite("shortcut_iterations", &BiRRTOptions::shortcut_iterations, "Shortcut attempts.")
      .def_readwrite("attempts", &BiRRTOptions::attempts,
                     "Searches per query: plan() returns the shortest solved path of up to this many (each "
                     "continuing the random stream; a direct edge or an invalid start or goal stops early).")
      .def_readwrite("clearance", &BiRRTOptions::clearance,
                     "Gap (m) kept between arms along the path (self pairs and ground: exact); 0: none.")
      .def_readwrite("arm_priority", &BiRRTOptions::arm_priority,
                     "With attempts > 1 and > 0: the searches are ranked by the sum over arms of "
                     "(1 + arm_priority * rank) times the arm's own path length, rank 0..1 by the arm's "
                     "start-goal joint distance, so the arms with the farthest to go move most directly; "
                     "0: the shortest composite path.")
      .def_readwrite("seed", &BiRRTOptions::seed, "Seed of the planner's random stream.");

  py::class_<PyPlanResult>(m, "PlanResult", "Outcome of one planning query.")
      .def_property_readonly("success", [](const PyPlanResult& r) { return r.result.success; },
                             "Whether a collision-free path was found.")
      .def_property_readonly("status", [](const PyPlanResult& r) { return r.result.status; },
                             "solved, invalid start, invalid goal, iteration limit or time limit.")
      .def_property_readonly("path", [](const PyPlanResult& r) { return path_array(r.result.path, r.num_arms); },
                             "Waypoints (T, n, 6): exactly start first and goal last; empty on failure.")
      .def_property_readonly("iterations", [](const PyPlanResult& r) { return r.result.iterations; },
                             "Random samples drawn.")
      .def_property_readonly("collision_checks", [](const PyPlanResult& r) { return r.result.collision_checks; },
                             "Composite collision checks made.")
      .def_property_readonly("time", [](const PyPlanResult& r) { return r.result.seconds; }, "Wall time (s).")
      .def_property_readonly("path_length", [](const PyPlanResult& r) { return r.result.path_length; },
                             "Euclidean joint-space length (rad).")
      .def_property_readonly("raw_path_length", [](const PyPlanResult& r) { return r.result.raw_path_length; },
                             "Length before shortcutting (rad).")
      .def_property_readonly("tree_nodes", [](const PyPlanResult& r) { return r.result.tree_nodes; },
                             "Nodes in both trees at the end.")
      .def("__bool__", [](const PyPlanResult& r) { return r.result.success; })
      .def("__repr__", [](const PyPlanResult& r) {
        return "PlanResult(status='" + r.result.status + "', waypoints=" + std::to_string(r.result.waypoints) +
               ", iterations=" + std::to_string(r.result.iterations) + ", time=" +
               std::to_string(r.result.seconds) + ")";
      });

  py::class_<PyBiRRT>(m, "BiRRT",
                      "Centralized BiRRT (RRT-Connect) in the composite joint space of a team: backend "
                      "'native' or 'ompl' (ompl::geometric::RRTConnect with the project's checker).")
      .def(py::init([](const Team& team, const std::string& backend, int max_iterations, double resolution,
                       std::uint64_t seed, double range, bool shortcut, int shortcut_iterations, bool try_direct,
                       double clearance, int attempts, double arm_priority) {
             BiRRTOptions o;
             o.clearance = clearance;
             o.attempts = attempts;
             o.arm_priority = arm_priority;
             o.max_iterations = max_iterations;
             o.resolution = resolution;
             o.seed = seed;
             o.range = range;
             o.shortcut = shortcut;
             o.shortcut_iterations = shortcut_iterations;
             o.try_direct = try_direct;
             return std::make_unique<PyBiRRT>(team, backend, o);
           }),
           py::arg("team"), py::kw_only(), py::arg("backend") = "native", py::arg("max_iterations") = 4000,
           py::arg("resolution") = 0.05, py::arg("seed") = 0, py::arg("range") = 1.0, py::arg("shortcut") = false,
           py::arg("shortcut_iterations") = 200, py::arg("try_direct") = true,
           py::arg("clearance") = 0.0, py::arg("attempts") = 1, py::arg("arm_priority") = 0.0)
      .def("plan", &PyBiRRT::plan, py::arg("start"), py::arg("goal"), py::arg("time_limit") = py::none(),
           "Plans from start to goal (n, 6) each; returns a PlanResult.")
      .def_property_readonly("backend", [](const PyBiRRT& p) { return std::string(p.planner().backend()); })
      .def_property_readonly("options", [](const PyBiRRT& p) { return p.planner().options(); },
                             "The options in force (range resolved).");

  m.def("available_planner_backends", &available_planner_backends, "Planner backends compiled in.");
}

// The demonstrations of tasks `keys` of a source, planned (and executed) on a thread pool.
std::vector<ExpertDemo> plan_expert_demos(const TaskSource& tasks, const py::object& keys, const EnvConfig& config,
                                          const std::string& backend, const BiRRTOptions& birrt,
                                          const ExpertActionOptions& actions, bool execute, int threads,
                                          double retry_resolution) {
  py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast> k =
      py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(keys);
  if (!k || k.ndim() != 1) throw py::value_error("expected keys as a 1-d array of task indices");
  std::vector<std::uint64_t> key_list(k.data(), k.data() + k.size());
  if (tasks.size() >= 0) {
    for (auto key : key_list) {
      if (key >= static_cast<std::uint64_t>(tasks.size())) {
        throw py::value_error("expected task indices below " + std::to_string(tasks.size()) + ", got " +
                              std::to_string(key));
      }
    }
  }
  ExpertOptions o;
  o.backend = backend;
  o.birrt = birrt;
  o.actions = actions;
  o.execute = execute;
  o.retry_resolution = retry_resolution;
  py::gil_scoped_release release;
  return plan_experts(tasks, key_list, config, o, threads);
}

// plan_experts' flat arrays: per-task fields, waypoint rows and (with return_actions) action rows.
py::dict expert_arrays(const std::vector<ExpertDemo>& demos, bool return_actions) {
  const py::ssize_t K = static_cast<py::ssize_t>(demos.size());
  py::ssize_t way_rows = 0, act_rows = 0;
  for (const auto& d : demos) {
    way_rows += static_cast<py::ssize_t>(d.waypoints.size() / kDof);
    act_rows += static_cast<py::ssize_t>(d.actions.size() / kDof);
  }
  py::array_t<std::uint64_t> task_index(K);
  py::array_t<std::int32_t> num_arms(K), iterations(K), waypoint_counts(K), steps(K), action_counts(K);
  py::array_t<std::int64_t> checks(K);
  py::array_t<bool> success(K), executed(K), reached(K), collided(K), retried(K), cleared(K);
  py::array_t<double> seconds(K), length(K), raw_length(K);
  py::list status;
  py::array_t<double> waypoints({way_rows, py::ssize_t{kDof}});
  py::array_t<double> action_rows({return_actions ? act_rows : 0, py::ssize_t{kDof}});
  py::ssize_t w = 0, a = 0;
  for (py::ssize_t i = 0; i < K; ++i) {
    const ExpertDemo& d = demos[i];
    task_index.mutable_data()[i] = d.task_key;
    num_arms.mutable_data()[i] = d.num_arms;
    iterations.mutable_data()[i] = d.plan.iterations;
    checks.mutable_data()[i] = d.plan.collision_checks;
    success.mutable_data()[i] = d.plan.success;
    seconds.mutable_data()[i] = d.plan.seconds;
    length.mutable_data()[i] = d.plan.path_length;
    raw_length.mutable_data()[i] = d.plan.raw_path_length;
    executed.mutable_data()[i] = d.executed;
    reached.mutable_data()[i] = d.reached;
    collided.mutable_data()[i] = d.collided;
    retried.mutable_data()[i] = d.retried;
    cleared.mutable_data()[i] = d.cleared;
    steps.mutable_data()[i] = d.steps;
    status.append(d.plan.status);
    const int dof = std::max(1, d.num_arms * kDof);
    waypoint_counts.mutable_data()[i] = static_cast<std::int32_t>(d.waypoints.size() / dof);
    action_counts.mutable_data()[i] = static_cast<std::int32_t>(d.actions.size() / dof);
    std::copy(d.waypoints.begin(), d.waypoints.end(), waypoints.mutable_data() + w * kDof);
    w += static_cast<py::ssize_t>(d.waypoints.size() / kDof);
    if (return_actions) {
      std::copy(d.actions.begin(), d.actions.end(), action_rows.mutable_data() + a * kDof);
      a += static_cast<py::ssize_t>(d.actions.size() / kDof);
    }
  }
  py::dict out;
  out["task_index"] = task_index;
  out["num_arms"] = num_arms;
  out["status"] = status;
  out["success"] = success;
  out["iterations"] = iterations;
  out["collision_checks"] = checks;
  out["seconds"] = seconds;
  out["path_length"] = length;
  out["raw_path_length"] = raw_length;
  out["executed"] = executed;
  out["reached"] = reached;
  out["collided"] = collided;
  out["retried"] = retried;
  out["cleared"] = cleared;
  out["steps"] = steps;
  out["waypoint_counts"] = waypoint_counts;
  out["waypoints"] = waypoints;
  out["action_counts"] = action_counts;
  if (return_actions) out["actions"] = action_rows;
  return out;
}

// Demonstrations: paths to env actions, and the batched planning of tasks.
void init_expert(py::module_& m) {
  m.def("path_to_actions", [](const py::object& path, double angle_tolerance, double max_step,
                              const EnvConfig& config) {
    int n = 0;
    std::vector<double> flat = path_argument(path, n);
    ExpertActionOptions o;
    o.angle_tolerance = angle_tolerance;
    o.max_step = max_step;
    std::vector<double> actions;
    {
      py::gil_scoped_release release;
      actions = path_to_actions(EnvModel(config), flat, n, o);
    }
    return path_array(actions, n);
  }, py::arg("path"), py::arg("angle_tolerance") = 0.01, py::arg("max_step") = 0.5,
     py::arg("config") = EnvConfig{},
     "Env actions (K, n, 6) that execute a path (T, n, 6) from its first waypoint: the path is "
     "decimated with the angle tolerance, then every action moves the joints along the current "
     "segment (at most max_step per joint), ending exactly on each kept waypoint.");

  py::class_<ExpertActionOptions>(m, "ExpertActionOptions", "Options of the path -> action conversion.")
      .def(py::init<>())
      .def_readwrite("angle_tolerance", &ExpertActionOptions::angle_tolerance, "Decimation angle tolerance (rad).")
      .def_readwrite("max_step", &ExpertActionOptions::max_step, "Largest joint step of an action (rad).");

  m.def("plan_experts", [](const TaskSource& tasks, const py::object& keys, const EnvConfig& config,
                           const std::string& backend, const BiRRTOptions& birrt,
                           const ExpertActionOptions& actions, bool execute, int threads, bool return_actions,
                           double retry_resolution) {
    return expert_arrays(plan_expert_demos(tasks, keys, config, backend, birrt, actions, execute, threads,
                                           retry_resolution),
                         return_actions);
  }, py::arg("tasks"), py::arg("keys"), py::arg("config") = EnvConfig{}, py::arg("backend") = "native",
     py::arg("birrt") = BiRRTOptions{}, py::arg("actions") = ExpertActionOptions{}, py::arg("execute") = true,
     py::arg("threads") = 0, py::arg("return_actions") = false, py::arg("retry_resolution") = 0.01,
     "Plans (and executes through the env) tasks `keys` of a source on a thread pool; returns flat "
     "arrays: per task fields, waypoints rows (sum of waypoint_counts * num_arms, 6) and, with "
     "return_actions, action rows (sum of action_counts * num_arms, 6). With birrt.clearance > 0 (m) "
     "paths keep that gap between arms; a task whose plan with it fails is planned without it "
     "('cleared' says which kept it).");

  m.def("decimate_path", [](const py::object& path, double angle_tolerance) {
    int n = 0;
    std::vector<double> flat = path_argument(path, n);
    return path_array(decimate_path(flat, n * kDof, angle_tolerance), n);
  }, py::arg("path"), py::arg("angle_tolerance") = 0.01,
     "The path without the interior waypoints where it turns by less than the angle tolerance.");
}

}  // namespace

void init_planning(py::module_& m) {
  init_baseline(m);
  init_safety_filter(m);
  init_birrt(m);
  init_expert(m);
}

}  // namespace armada::bindings
