// Bindings of armada/env: EnvConfig, task sources and the batched env (zero-copy numpy views of
// its buffers, GIL released while it steps).
#include <pybind11/stl.h>

#include <algorithm>
#include <cstring>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "armada/env/batched_env.hpp"
#include "common.hpp"

namespace armada::bindings {

namespace {

// A numpy view of a C++ buffer that keeps its owner alive.
template <typename T>
py::array view(const py::object& owner, T* data, std::vector<py::ssize_t> shape, const char* dtype = nullptr) {
  const py::dtype dt = dtype ? py::dtype(dtype) : py::dtype::of<T>();
  return py::array(dt, std::move(shape), data, owner);
}

// A finite double array of a task list: (T,) per task (width 0) or (R, width) per arm row.
DoubleArray task_array(const py::object& obj, const char* name, py::ssize_t width) {
  DoubleArray a = finite_array(obj, name);
  if (width > 0 && (a.ndim() != 2 || a.shape(1) != width)) {
    bad_shape(name, "(R, " + std::to_string(width) + ")", a);
  }
  if (width == 0 && a.ndim() != 1) bad_shape(name, "(T,)", a);
  return a;
}

template <typename T>
std::vector<T> to_vector(const py::object& obj, const char* name, py::ssize_t width) {
  DoubleArray a = task_array(obj, name, width);
  std::vector<T> out(a.size());
  for (py::ssize_t i = 0; i < a.size(); ++i) out[i] = static_cast<T>(a.data()[i]);
  return out;
}

// The env's options: EnvConfig and its curriculum.
void init_env_config(py::module_& m) {
  py::class_<CurriculumLevel>(m, "CurriculumLevel", "Reach tolerances of one curriculum level.")
      .def(py::init<double, double>(), py::arg("position_tolerance"), py::arg("orientation_tolerance"))
      .def_readwrite("position_tolerance", &CurriculumLevel::position_tolerance, "Position tolerance (m).")
      .def_readwrite("orientation_tolerance", &CurriculumLevel::orientation_tolerance,
                     "Orientation tolerance (rad).")
      .def("__repr__", [](const CurriculumLevel& l) {
        return "CurriculumLevel(" + std::to_string(l.position_tolerance) + ", " +
               std::to_string(l.orientation_tolerance) + ")";
      });

  py::class_<CurriculumConfig>(m, "CurriculumConfig", "Options of the reach-tolerance curriculum.")
      .def(py::init<>())
      .def_readwrite("enabled", &CurriculumConfig::enabled, "Whether the batched env applies the curriculum.")
      .def_readwrite("levels", &CurriculumConfig::levels, "Levels from loosest to tightest.")
      .def_readwrite("graduation_success", &CurriculumConfig::graduation_success,
                     "Graduate when success over the window exceeds this.")
      .def_readwrite("window", &CurriculumConfig::window, "Episodes the success rate is taken over.");

  py::class_<EnvConfig>(m, "EnvConfig",
                        "Options of the multi-arm env (defaults: the paper's, as configs/env/default.yaml).")
      .def(py::init<>())
      .def_static("from_yaml_file", &EnvConfig::from_yaml_file, py::arg("path"),
                  "Loads a config from a YAML file; left-out keys keep their defaults.")
      .def_static("from_yaml_string", &EnvConfig::from_yaml_string, py::arg("text"),
                  "Loads a config from YAML text; left-out keys keep their defaults.")
      .def("to_yaml", &EnvConfig::to_yaml, "The config as YAML text.")
      .def("validate", &EnvConfig::validate, "Raises ValueError naming the first field out of range.")
      .def_readwrite("substeps", &EnvConfig::substeps, "Physics substeps per action.")
      .def_readwrite("substep_dt", &EnvConfig::substep_dt, "Duration of one substep (s).")
      .def_readwrite("kp", &EnvConfig::kp, "Proportional gain per substep.")
      .def_readwrite("action_limit", &EnvConfig::action_limit, "Joint steps are clipped to +-this (rad).")
      .def_readwrite("max_steps", &EnvConfig::max_steps, "Actions per episode before truncation.")
      .def_readwrite("collision_penalty", &EnvConfig::collision_penalty, "Reward per substep in collision.")
      .def_readwrite("reach_reward", &EnvConfig::reach_reward, "Reward per substep within tolerance.")
      .def_readwrite("team_reward", &EnvConfig::team_reward, "Reward per substep to all when all reach.")
      .def_readwrite("position_tolerance", &EnvConfig::position_tolerance, "Reach tolerance on position (m).")
      .def_readwrite("orientation_tolerance", &EnvConfig::orientation_tolerance,
                     "Reach tolerance on orientation (rad).")
      .def_readwrite("observation_radius", &EnvConfig::observation_radius,
                     "Arms within this base distance are observed (m); 0: each arm observes itself alone.")
      .def_readwrite("collision_backend", &EnvConfig::collision_backend, "native, fcl or bullet.")
      .def_readwrite("curriculum", &EnvConfig::curriculum, "The tolerance curriculum (training).")
      .def("__repr__", [](const EnvConfig& c) { return "EnvConfig:\n" + c.to_yaml(); });

}

// The sources of episodes: a task list, or the sampler drawing tasks from keys.
void init_task_sources(py::module_& m) {
  py::class_<TaskSource, std::shared_ptr<TaskSource>>(m, "TaskSource", "A source of episodes for the batched env.")
      .def_property_readonly("size", &TaskSource::size, "Number of tasks, -1 for the unbounded sampler.")
      .def_property_readonly("max_arms", &TaskSource::max_arms, "Largest arm count.")
      .def("tasks", [](const TaskSource& source, const py::object& keys) {
        py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast> k =
            py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(keys);
        if (!k || k.ndim() != 1) throw py::value_error("expected keys as a 1-d array");
        std::vector<Task> tasks(k.size());
        {
          py::gil_scoped_release release;
          for (py::ssize_t i = 0; i < k.size(); ++i) source.get(k.data()[i], tasks[i]);
        }
        return task_arrays(tasks);
      }, py::arg("keys"), "The tasks of `keys` as armada.TaskSet's flat arrays (a dict).");

  py::class_<TaskList, TaskSource, std::shared_ptr<TaskList>>(
      m, "TaskList", "A fixed list of tasks in C++ (built from an armada.TaskSet's flat arrays).")
      .def(py::init([](const py::object& arm_counts, const py::object& speed, const py::object& difficulty,
                       const py::object& base_poses, const py::object& start, const py::object& goal,
                       const py::object& goal_end, const py::object& target_poses) {
             // The float arrays are viewed, not copied: an array that is already float64 and
             // C-contiguous is used as it is (others are converted once), and the list holds a
             // reference to each so they live as long as it does.
             auto* held = new std::vector<DoubleArray>();
             std::shared_ptr<const void> owner(held, [](const void* p) {
               py::gil_scoped_acquire gil;
               delete static_cast<const std::vector<DoubleArray>*>(p);
             });
             auto view = [&](const py::object& obj, const char* name, py::ssize_t width) {
               DoubleArray a = task_array(obj, name, width);
               held->push_back(a);
               return TaskList::Span{a.data(), static_cast<std::size_t>(a.size())};
             };
             return std::make_shared<TaskList>(to_vector<int>(arm_counts, "arm_counts", 0), view(speed, "speed", 0),
                                               view(difficulty, "difficulty", 0), view(base_poses, "base_poses", 7),
                                               view(start, "start", kDof), view(goal, "goal", kDof),
                                               view(goal_end, "goal_end", kDof),
                                               view(target_poses, "target_poses", 7), owner);
           }),
           py::arg("arm_counts"), py::arg("speed"), py::arg("difficulty"), py::arg("base_poses"), py::arg("start"),
           py::arg("goal"), py::arg("goal_end"), py::arg("target_poses"),
           "A list viewing the arrays (float64 C-contiguous ones without a copy): they must not change while "
           "it lives.")
      .def("__len__", &TaskList::size)
      .def_property_readonly("owned_bytes", &TaskList::owned_bytes,
                             "Bytes of task data the list holds itself (arm counts and its row index; the arrays "
                             "are the TaskSet's).");

  py::class_<TaskSamplerSource, TaskSource, std::shared_ptr<TaskSamplerSource>>(
      m, "TaskSamplerSource", "Tasks sampled online by the paper's sampler (UR5 arms).")
      .def(py::init([](int arms_min, int arms_max, bool dynamic, const TaskSamplerOptions& options) {
             return std::make_shared<TaskSamplerSource>(arms_min, arms_max, dynamic, options);
           }),
           py::arg("arms_min"), py::arg("arms_max"), py::arg("dynamic") = false,
           py::arg("options") = TaskSamplerOptions{});

}

// BatchedEnv's buffers as zero-copy numpy views, and the step's outputs all at once.
void define_batched_env_views(py::class_<BatchedEnv>& batched) {
  // The views that `outputs` returns (every buffer a step rewrites), by name.
  struct Output {
    const char* name;
    std::function<py::array(const py::object&)> view;
  };
  auto outputs = std::make_shared<std::vector<Output>>();
  // Zero-copy views of the buffers: name, buffer, whether it has an arm axis, the trailing dims
  // (0: max_arms), dtype and doc; the step's outputs also go to `outputs`.
  auto add_view = [&batched, outputs](const char* name, auto getter, bool per_arm, std::vector<py::ssize_t> tail,
                                      const char* dtype, const char* doc, bool step_output = true) {
    auto make = [getter, per_arm, tail, dtype](const py::object& self) {
      auto& env = self.cast<BatchedEnv&>();
      std::vector<py::ssize_t> shape{env.num_envs()};
      if (per_arm) shape.push_back(env.max_arms());
      for (py::ssize_t t : tail) shape.push_back(t ? t : env.max_arms());  // 0 stands for max_arms
      return view(self, (env.*getter)(), shape, dtype);
    };
    batched.def_property_readonly(name, make, doc);
    if (step_output) outputs->push_back({name, make});
  };
  add_view("observations", &BatchedEnv::observations, true, {0, obs::kElementSize}, nullptr,
           "Observations (num_envs, max_arms, max_arms, 107) float32: each arm slot's neighbour sequence.");
  add_view("lengths", &BatchedEnv::lengths, true, {}, nullptr,
           "Sequence length of every arm slot (num_envs, max_arms) int32; 0 for empty slots.");
  add_view("num_arms", &BatchedEnv::num_arms, false, {}, nullptr, "Arm count of every env (num_envs,) int32.");
  add_view("rewards", &BatchedEnv::rewards, true, {}, nullptr, "Per-arm rewards of the latest step.");
  add_view("terminated", &BatchedEnv::terminated, false, {}, "bool", "Episode ended by collision or success.");
  add_view("truncated", &BatchedEnv::truncated, false, {}, "bool", "Episode hit max_steps.");
  add_view("success", &BatchedEnv::success, false, {}, "bool", "Every arm reached its target, no collision.");
  add_view("collided", &BatchedEnv::collided, true, {}, "bool", "Per-arm collision flags.");
  add_view("reached", &BatchedEnv::reached, true, {}, "bool", "Per-arm within-tolerance flags.");
  add_view("position_error", &BatchedEnv::position_error, true, {}, nullptr, "Per-arm position error (m).");
  add_view("orientation_error", &BatchedEnv::orientation_error, true, {}, nullptr,
           "Per-arm orientation error (rad).");
  add_view("episode_steps", &BatchedEnv::episode_steps, false, {}, nullptr, "Actions taken in each episode.");
  add_view("task_keys", &BatchedEnv::task_keys, false, {}, nullptr,
           "Task index (task list) or key (sampler) of each env's episode, uint64.");
  add_view("joint_positions", &BatchedEnv::joint_positions, true, {kDof}, nullptr,
           "Joint positions (num_envs, max_arms, 6).", false);
  add_view("ee_poses", &BatchedEnv::ee_poses, true, {7}, nullptr, "World end-effector poses (num_envs, max_arms, 7).",
           false);
  add_view("target_poses", &BatchedEnv::target_poses, true, {7}, nullptr, "World target poses (num_envs, max_arms, 7).",
           false);
  add_view("base_poses", &BatchedEnv::base_poses, true, {7}, nullptr, "World base poses (num_envs, max_arms, 7).", false);
  add_view("goal_configurations", &BatchedEnv::goal_configurations, true, {kDof}, nullptr,
           "Configurations whose end effectors are the current targets (num_envs, max_arms, 6).", false);
  batched.def("outputs", [outputs](const py::object& self, bool copy) {
    py::dict out;
    for (const Output& o : *outputs) {
      py::array a = o.view(self);
      if (copy) {
        py::array c(a.dtype(), std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
        std::memcpy(c.mutable_data(), a.data(), static_cast<size_t>(a.nbytes()));
        a = c;
      }
      out[o.name] = a;
    }
    return out;
  }, py::arg("copy") = true,
     "Every buffer a step or reset rewrites (observations, lengths, num_arms, rewards, terminated, truncated, "
     "success, collided, reached, position_error, orientation_error, episode_steps, task_keys), by name, in one "
     "call: copies (copy=True) or the views the properties give.");
}

// The batched env: construction, reset, step and its counters.
void init_batched_env(py::module_& m) {
  py::class_<BatchedEnv> batched(m, "BatchedEnv",
                         "Many multi-arm envs stepped at once in C++. Its buffers are exposed as numpy views "
                         "(rewritten in place by every reset and step; copy what you keep).");
  batched
      .def(py::init([](const EnvConfig& config, std::shared_ptr<TaskSource> tasks, int num_envs, int max_arms,
                       int threads, bool autoreset, bool sequential) {
             BatchedEnvOptions o;
             o.num_envs = num_envs;
             o.max_arms = max_arms;
             o.threads = threads;
             o.autoreset = autoreset;
             o.sequential = sequential;
             return std::make_unique<BatchedEnv>(config, std::move(tasks), o);
           }),
           py::arg("config"), py::arg("tasks"), py::arg("num_envs") = 1, py::arg("max_arms") = 0,
           py::arg("threads") = 1, py::arg("autoreset") = true, py::arg("sequential") = false)
      .def("reset", [](BatchedEnv& env, std::uint64_t seed) {
        py::gil_scoped_release release;
        env.reset(seed);
      }, py::arg("seed"), "Resets every env; env e's random stream is seeded from (seed, e).")
      .def("reset_env", [](BatchedEnv& env, int e, std::optional<std::uint64_t> seed) {
        py::gil_scoped_release release;
        env.reset_env(e, seed);
      }, py::arg("env"), py::arg("seed") = py::none(), "Resets one env (reseeding it when a seed is given).")
      .def("reset_env_with_task", [](BatchedEnv& env, int e, const TaskSource& source, std::uint64_t key) {
        Task task;
        py::gil_scoped_release release;
        source.get(key, task);
        env.reset_env_with_task(e, task);
      }, py::arg("env"), py::arg("source"), py::arg("key"), "Resets one env onto task `key` of a source.")
      .def("step", [](BatchedEnv& env, const py::object& actions) {
        DoubleArray a = finite_array(actions, "actions");
        const py::ssize_t E = env.num_envs(), A = env.max_arms();
        if (a.ndim() != 3 || a.shape(0) != E || a.shape(1) != A || a.shape(2) != kDof) {
          bad_shape("actions", "(" + std::to_string(E) + ", " + std::to_string(A) + ", 6)", a);
        }
        py::gil_scoped_release release;
        env.step(a.data());
      }, py::arg("actions"), "Steps every env with actions (num_envs, max_arms, 6) in rad.")
      .def_property_readonly("num_envs", &BatchedEnv::num_envs, "Number of envs.")
      .def_property_readonly("max_arms", &BatchedEnv::max_arms, "Arm slots per env.")
      .def_property_readonly("episodes_finished", &BatchedEnv::episodes_finished, "Episodes finished so far.")
      .def_property_readonly("collision_queries", &BatchedEnv::collision_queries,
                             "(checks, exact, gjk): collision queries of every env so far, how many ran an exact "
                             "polytope test (the native backend's confirmations) and how many a GJK search.")
      .def_property_readonly("curriculum_level", [](const BatchedEnv& env) -> py::object {
        return env.curriculum() ? py::int_(env.curriculum()->level()) : py::object(py::none());
      }, "Current curriculum level (None when the curriculum is off).")
      .def_property_readonly("curriculum_success_rate", [](const BatchedEnv& env) -> py::object {
        return env.curriculum() ? py::float_(env.curriculum()->success_rate()) : py::object(py::none());
      }, "Success rate over the curriculum window at the current level.")
      .def("set_curriculum_level", &BatchedEnv::set_curriculum_level, py::arg("level"),
           "Jumps to a curriculum level (for resuming training).")
      .def_property_readonly("position_tolerance", [](const BatchedEnv& env) {
        return env.data(0).position_tolerance;
      }, "Position tolerance in force (m).")
      .def_property_readonly("orientation_tolerance", [](const BatchedEnv& env) {
        return env.data(0).orientation_tolerance;
      }, "Orientation tolerance in force (rad).");
  define_batched_env_views(batched);
}

}  // namespace

void init_env(py::module_& m) {
  init_env_config(m);
  init_task_sources(m);
  init_batched_env(m);
}

}  // namespace armada::bindings
