// Bindings of armada/collision: Team and CollisionChecker (native, fcl, bullet backends).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <cmath>

#include "armada/collision/collision_checker.hpp"
#include "common.hpp"

namespace armada::bindings {

namespace {

// A Python-facing checker: owns the backend, checks shapes, releases the GIL for C++ work.
class PyChecker {
 public:
  PyChecker(const Team& team, const std::string& backend, double clearance)
      : checker_(make_clearance_checker(team, clearance, backend)) {}

  const Team& team() const { return checker_->team(); }
  CollisionChecker& checker() { return *checker_; }

  // Q of shape (n, 6) or (B, n, 6); sets batch to B (which may be 0: an empty batch) or to -1 for
  // a single configuration.
  DoubleArray configurations(const py::object& obj, bool allow_batch, py::ssize_t& batch) const {
    DoubleArray q = finite_array(obj, "Q");
    const py::ssize_t n = team().size();
    if (q.ndim() == 2 && q.shape(0) == n && q.shape(1) == kDof) {
      batch = -1;
    } else if (allow_batch && q.ndim() == 3 && q.shape(1) == n && q.shape(2) == kDof) {
      batch = q.shape(0);
    } else {
      const std::string ns = std::to_string(n);
      bad_shape("Q", allow_batch ? "(" + ns + ", 6) or (B, " + ns + ", 6)" : "(" + ns + ", 6)", q);
    }
    return q;
  }

  TeamConfiguration as_config(const double* p) const {
    return Eigen::Map<const TeamConfiguration>(p, team().size(), kDof);
  }

 private:
  std::unique_ptr<CollisionChecker> checker_;
};

// A binding of one of the checker's distance queries (min_distance, arm_distance) at Q (n, 6).
auto distance_query(double (CollisionChecker::*query)(const TeamConfiguration&)) {
  return [query](PyChecker& c, const py::object& Q) {
    py::ssize_t B;
    DoubleArray q = c.configurations(Q, false, B);
    const TeamConfiguration cfg = c.as_config(q.data());
    py::gil_scoped_release release;
    return (c.checker().*query)(cfg);
  };
}

void define_checker_queries(py::class_<PyChecker>& c) {
  c
      .def(py::init<const Team&, const std::string&, double>(), py::arg("team"), py::arg("backend") = "native",
           py::arg("clearance") = 0.0,
           "A checker for `team`. Backends: 'native' (default: SIMD capsules as the broad phase, every "
           "capsule contact confirmed by GJK on the link's convex polytope, so verdicts are the exact "
           "geometry's), 'capsules' (the capsule model alone, conservative), 'exact' (Bullet GJK/EPA on "
           "the convex polytopes: the reference), 'fcl' and 'bullet' (the capsule model, for cross-checks). "
           "With clearance > 0 (m), two arms closer than it also count as colliding (backend "
           "'clearance'; self pairs and the ground keep the backend's geometry), as planners with a "
           "clearance see it.")
      .def_property_readonly("backend", [](PyChecker& c) { return c.checker().backend(); }, "Backend name.")
      .def_property_readonly("team", &PyChecker::team, py::return_value_policy::reference_internal,
                             "The team (a copy owned by the checker).")
      .def_property_readonly("checks", [](PyChecker& c) { return c.checker().checks(); },
                             "Configurations checked so far.")
      .def_property_readonly("exact_queries", [](PyChecker& c) { return c.checker().exact_queries(); },
                             "Queries so far that ran an exact convex-polytope test (the native backend "
                             "runs one only where the capsules find a contact).")
      .def_property_readonly("gjk_queries", [](PyChecker& c) { return c.checker().gjk_queries(); },
                             "Of those, the queries that ran a GJK search (the links' boxes or the axis that "
                             "last separated a pair settle the rest).")
      .def("in_collision", [](PyChecker& c, const py::object& Q) -> py::object {
        py::ssize_t B;
        DoubleArray q = c.configurations(Q, true, B);
        if (B < 0) {
          const TeamConfiguration cfg = c.as_config(q.data());
          py::gil_scoped_release release;
          return py::bool_(c.checker().in_collision(cfg));
        }
        py::array_t<bool> out(B);
        bool* o = out.mutable_data();
        const double* p = q.data();
        {
          py::gil_scoped_release release;
          c.checker().in_collision_batch(p, static_cast<size_t>(B), o);
        }
        return std::move(out);
      }, py::arg("Q"),
         "Q (n, 6) -> bool, or (B, n, 6) -> (B,) bool: whether each configuration collides. A batch is one "
         "C++ call; the native backend checks 8 / n configurations of a team of n <= 4 arms per query "
         "(its SIMD lanes across configurations), with the same verdicts as one by one.")
      .def("colliding_arms", [](PyChecker& c, const py::object& Q) {
        py::ssize_t B;
        DoubleArray q = c.configurations(Q, false, B);
        std::vector<char> flags;
        const TeamConfiguration cfg = c.as_config(q.data());
        {
          py::gil_scoped_release release;
          c.checker().colliding_arms(cfg, flags);
        }
        py::array_t<bool> out(static_cast<py::ssize_t>(flags.size()));
        for (size_t i = 0; i < flags.size(); ++i) out.mutable_data()[i] = flags[i] != 0;
        return out;
      }, py::arg("Q"), "(n,) bool: which arms are in any collision at Q (n, 6).");
}

void define_checker_distances_and_motions(py::class_<PyChecker>& c) {
  c
      .def("moving_arm_collisions", [](PyChecker& c, const py::object& Q, const py::object& samples) {
        py::ssize_t B;
        DoubleArray q = c.configurations(Q, false, B);
        const TeamConfiguration cfg = c.as_config(q.data());
        DoubleArray s = DoubleArray::ensure(samples);
        if (!s || s.ndim() != 2 || s.shape(1) != kDof) throw py::value_error("expected samples (K, 6) of the last arm");
        for (py::ssize_t i = 0; i < s.size(); ++i) {
          if (!std::isfinite(s.data()[i])) throw py::value_error("expected finite joint positions in the samples");
        }
        py::array_t<bool> out(s.shape(0));
        bool* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          c.checker().moving_arm_collisions(cfg, s.data(), static_cast<size_t>(s.shape(0)), o);
        }
        return out;
      }, py::arg("Q"), py::arg("samples"),
         "(K,) bool: whether the team's last arm, at each of the K configurations `samples` (K, 6) while the "
         "others hold Q (n, 6), touches itself, the ground or another arm (colliding_arms' verdict for it); "
         "the others' contacts among themselves do not count. The native backend checks several samples per "
         "query (the safety filter's way checks).")
      .def("min_distance", distance_query(&CollisionChecker::min_distance), py::arg("Q"),
         "Smallest signed separation (m) between any two bodies that may collide, the ground "
         "included; <= 0 when in collision.")
      .def("arm_distance", distance_query(&CollisionChecker::arm_distance), py::arg("Q"),
         "Smallest signed separation (m) between bodies of two different arms (min_distance "
         "without the self pairs and the ground); <= 0 when two arms touch, inf for one arm.")
      .def("arm_distance_within", [](PyChecker& c, const py::object& Q, double cap) {
        if (std::isnan(cap)) throw py::value_error("expected a cap (m), got nan");
        py::ssize_t B;
        DoubleArray q = c.configurations(Q, false, B);
        const TeamConfiguration cfg = c.as_config(q.data());
        py::gil_scoped_release release;
        return c.checker().arm_distance_within(cfg, cap);
      }, py::arg("Q"), py::arg("cap"),
         "arm_distance(Q) where it is <= cap (m), else some value > cap (possibly inf): the cheaper query "
         "of a caller that only wants arms nearer than cap (the native backend gives far arm and link "
         "pairs no exact test).")
      .def("motion_in_collision", [](PyChecker& c, const py::object& Qa, const py::object& Qb, double resolution) {
        if (!(resolution > 0) || !std::isfinite(resolution)) {
          throw py::value_error("expected a positive finite resolution, got " + std::to_string(resolution));
        }
        py::ssize_t B;
        DoubleArray a = c.configurations(Qa, false, B), b = c.configurations(Qb, false, B);
        const TeamConfiguration ca = c.as_config(a.data()), cb = c.as_config(b.data());
        py::gil_scoped_release release;
        return c.checker().motion_in_collision(ca, cb, resolution);
      }, py::arg("Qa"), py::arg("Qb"), py::arg("resolution") = 0.05,
         "Whether the straight joint-space edge Qa -> Qb collides, sampled at `resolution` rad (max-norm).");
}

}  // namespace

void init_collision(py::module_& m) {
  py::class_<Team>(m, "Team", "A team of arms of one model at fixed base poses [x, y, z, qx, qy, qz, qw].")
      .def(py::init([](const py::object& poses, const ArmModel* model) {
             return Team(model ? *model : ArmModel::ur5(), base_poses(poses));
           }),
           py::arg("base_poses"), py::arg("model") = nullptr, py::keep_alive<1, 3>(),
           "A team from base poses (n, 7); the model defaults to the UR5.")
      .def_property_readonly("size", &Team::size, "Number of arms.")
      .def("__len__", &Team::size)
      .def_property_readonly("model", &Team::model, py::return_value_policy::reference_internal,
                             "The arm model shared by every arm.")
      .def_property_readonly("base_poses", [](const Team& t) {
        py::array_t<double> out({static_cast<py::ssize_t>(t.size()), py::ssize_t{7}});
        for (int i = 0; i < t.size(); ++i) Eigen::Map<Pose>(out.mutable_data(i, 0)) = t.base_pose(i);
        return out;
      }, "Base poses (n, 7).")
      .def("may_interact", &Team::may_interact, py::arg("i"), py::arg("j"),
           "Whether arms i and j are within twice the model's reach (the static broad phase).")
      .def("__repr__", [](const Team& t) { return "Team(" + std::to_string(t.size()) + " arms)"; });

  m.def("available_collision_backends", &available_collision_backends,
        "Backends compiled into this build: 'native' and 'capsules', and when found at build time 'exact' "
        "and 'bullet' (Bullet) and 'fcl' (FCL).");

  py::class_<PyChecker> py_checker(m, "CollisionChecker",
                        "Checks a team's composite configurations Q (n, 6) for self, arm-arm and "
                        "ground collisions. One instance is not thread-safe; make one per thread.");
  define_checker_queries(py_checker);
  define_checker_distances_and_motions(py_checker);
}

}  // namespace armada::bindings
