// Bindings of armada/robot: ArmModel (kinematics, IK, collision capsules).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "armada/robot/arm_model.hpp"
#include "common.hpp"

namespace armada::bindings {

namespace {

// Batched evaluation over q of shape (6,) or (B, 6); `row` writes `width` doubles per config.
template <typename Fn>
py::array batched(const ArmModel& model, const py::object& q_obj, const py::object& base_pose,
                  std::vector<py::ssize_t> item_shape, Fn row) {
  DoubleArray q = finite_array(q_obj, "q");
  const bool single = q.ndim() == 1;
  if (!((single && q.shape(0) == kDof) || (q.ndim() == 2 && q.shape(1) == kDof))) {
    bad_shape("q", "(6,) or (B, 6)", q);
  }
  const Transform base = base_transform(base_pose);
  const py::ssize_t B = single ? 1 : q.shape(0);
  py::ssize_t width = 1;
  for (auto s : item_shape) width *= s;
  std::vector<py::ssize_t> shape = item_shape;
  if (!single) shape.insert(shape.begin(), B);
  py::array_t<double> out(shape);
  double* o = out.mutable_data();
  const double* qd = q.data();
  {
    py::gil_scoped_release release;
    ArmData data(model);
    for (py::ssize_t b = 0; b < B; ++b) {
      forward_kinematics(model, base, Eigen::Map<const JointVector>(qd + kDof * b), data);
      row(data, o + width * b);
    }
  }
  return std::move(out);
}

void define_arm_model_properties(py::class_<ArmModel>& c) {
  c
      .def_static("ur5", &ArmModel::ur5, py::return_value_policy::reference,
                  "The shipped UR5 model (configs/robot/ur5.yaml, compiled in).")
      .def_static("from_yaml", &ArmModel::from_yaml_file, py::arg("path"),
                  "Loads a model written by `python -m armada.fit_capsules`.")
      .def_property_readonly("name", &ArmModel::name, "Model name.")
      .def_property_readonly("dof", [](const ArmModel&) { return kDof; }, "Number of joints (6).")
      .def_property_readonly("home", &ArmModel::home, "Home configuration (6,).")
      .def_property_readonly("lower", &ArmModel::lower, "Lower joint limits (6,).")
      .def_property_readonly("upper", &ArmModel::upper, "Upper joint limits (6,).")
      .def_property_readonly("velocity_limits", &ArmModel::velocity_limits, "Joint velocity limits (rad/s).")
      .def_property_readonly("reach", &ArmModel::reach,
                             "Upper bound on the distance of any collision capsule from the base (m).")
      .def_property_readonly("self_collision_pairs", [](const ArmModel& a) {
        std::vector<std::pair<std::string, std::string>> out;
        for (auto [fa, fb] : a.self_collision_pairs()) out.emplace_back(a.frames()[fa].name, a.frames()[fb].name);
        return out;
      }, "Link pairs the exact geometry checks for self collision (for the UR5 the original's 21).")
      .def("convex_polytopes", [](const ArmModel& a) {
        py::list out;
        for (const auto& c : a.convexes()) {
          py::array_t<double> v({static_cast<py::ssize_t>(c.vertices.size()), py::ssize_t{3}});
          for (size_t i = 0; i < c.vertices.size(); ++i) {
            for (int k = 0; k < 3; ++k) v.mutable_at(i, k) = c.vertices[i][k];
          }
          py::array_t<int> t({static_cast<py::ssize_t>(c.triangles.size()), py::ssize_t{3}});
          for (size_t i = 0; i < c.triangles.size(); ++i) {
            for (int k = 0; k < 3; ++k) t.mutable_at(i, k) = c.triangles[i][k];
          }
          py::dict d;
          d["link"] = a.frames()[c.frame].name;
          d["vertices"] = v;
          d["triangles"] = t;
          d["margin"] = c.margin;
          out.append(d);
        }
        return out;
      }, "The exact collision geometry: per link a dict with 'link', 'vertices' (k, 3) and "
         "'triangles' (m, 3) in the link frame, and 'margin' (m) it is inflated by.")
      .def_property_readonly("num_capsules", [](const ArmModel& a) { return a.capsules().size(); },
                             "Number of collision capsules.")
      .def_property_readonly("frame_names", [](const ArmModel& a) {
        std::vector<std::string> names;
        for (const auto& f : a.frames()) names.push_back(f.name);
        return names;
      }, "Frame names in model order.")
      .def_property_readonly("capsule_links", [](const ArmModel& a) {
        std::vector<std::string> names;
        for (const auto& c : a.capsules()) names.push_back(a.frames()[c.frame].name);
        return names;
      }, "The link of each capsule, in capsules() row order.")
      .def("ee_pose", [](const ArmModel& a, const py::object& q, const py::object& base) {
        return batched(a, q, base, {7}, [&a](const ArmData& d, double* o) {
          Eigen::Map<Pose>{o} = transform_to_pose(d.frames[a.end_effector()]);
        });
      }, py::arg("q"), py::arg("base_pose") = py::none(),
         "World pose [x, y, z, qx, qy, qz, qw] of the end effector (ee_link); q (6,) -> (7,), (B, 6) -> (B, 7).")
      .def("frame_pose", [](const ArmModel& a, const std::string& frame, const py::object& q, const py::object& base) {
        const int f = a.frame_index(frame);
        if (f < 0) throw py::value_error("unknown frame '" + frame + "'");
        return batched(a, q, base, {7}, [f](const ArmData& d, double* o) {
          Eigen::Map<Pose>{o} = transform_to_pose(d.frames[f]);
        });
      }, py::arg("frame"), py::arg("q"), py::arg("base_pose") = py::none(),
         "World pose of any frame by name (e.g. 'tool0'); shapes as ee_pose.");
}

void define_arm_model_queries(py::class_<ArmModel>& c) {
  c
      .def("link_positions", [](const ArmModel& a, const py::object& q, const py::object& base) {
        const py::ssize_t n = static_cast<py::ssize_t>(a.reference_points().size());
        return batched(a, q, base, {n, 3}, [&a](const ArmData& d, double* o) {
          for (const auto& p : a.reference_points()) {
            Eigen::Map<Vec3>{o} = d.frames[p.frame].apply(p.offset);
            o += 3;
          }
        });
      }, py::arg("q"), py::arg("base_pose") = py::none(),
         "World positions of the reference points (10, 3), or (B, 10, 3): base_link, shoulder, "
         "upper_arm, forearm, wrist_1, wrist_2, wrist_3 (centres of mass), ee_link, tool0, base.")
      .def("capsules", [](const ArmModel& a, const py::object& q, const py::object& base) {
        const py::ssize_t n = static_cast<py::ssize_t>(a.capsules().size());
        return batched(a, q, base, {n, 7}, [&a](const ArmData& d, double* o) {
          for (const auto& c : a.capsules()) {
            const Transform& T = d.frames[c.frame];
            Eigen::Map<Vec3>{o} = T.apply(c.a);
            Eigen::Map<Vec3>{o + 3} = T.apply(c.b);
            o[6] = c.radius;
            o += 7;
          }
        });
      }, py::arg("q"), py::arg("base_pose") = py::none(),
         "World capsules (C, 7) rows [ax, ay, az, bx, by, bz, r], or (B, C, 7): the whole collision model.")
      .def("jacobian", [](const ArmModel& a, const py::object& q, const py::object& base) {
        return batched(a, q, base, {6, kDof}, [&a](const ArmData& d, double* o) {
          Eigen::Map<Eigen::Matrix<double, 6, kDof, Eigen::RowMajor>>{o} = end_effector_jacobian(a, d);
        });
      }, py::arg("q"), py::arg("base_pose") = py::none(),
         "Geometric Jacobian (6, 6) of the end effector in the world frame (rows: linear, angular).")
      .def("ik", [](const ArmModel& a, const py::object& target, const py::object& seed, bool position_only,
                    int max_iterations, double position_tolerance, double orientation_tolerance,
                    const py::object& base) {
        DoubleArray t = finite_array(target, "target_pose");
        if (t.ndim() != 1 || (t.shape(0) != 7 && !(position_only && t.shape(0) == 3))) {
          bad_shape("target_pose", position_only ? "(7,) or (3,)" : "(7,)", t);
        }
        Pose goal = Pose::Zero();
        goal[6] = 1.0;
        if (t.shape(0) == 3) goal.head<3>() = Eigen::Map<const Vec3>(t.data());
        else goal = Eigen::Map<const Pose>(t.data());
        JointVector s = a.home();
        if (!seed.is_none()) {
          DoubleArray sa = finite_array(seed, "seed");
          if (sa.ndim() != 1 || sa.shape(0) != kDof) bad_shape("seed", "(6,)", sa);
          s = Eigen::Map<const JointVector>(sa.data());
        }
        if (max_iterations < 1) throw py::value_error("expected max_iterations >= 1");
        IkOptions opt;
        opt.position_only = position_only;
        opt.max_iterations = max_iterations;
        opt.position_tolerance = position_tolerance;
        opt.orientation_tolerance = orientation_tolerance;
        const Transform bt = base_transform(base);
        py::gil_scoped_release release;
        return inverse_kinematics(a, bt, goal, s, opt);
      }, py::arg("target_pose"), py::arg("seed") = py::none(), py::arg("position_only") = false,
         py::arg("max_iterations") = 200, py::arg("position_tolerance") = 1e-4,
         py::arg("orientation_tolerance") = 1e-3, py::arg("base_pose") = py::none(),
         "Damped-least-squares IK toward a world target pose (7,) (or a position (3,) when "
         "position_only), from seed (default: home). Respects joint limits; returns an IkResult.")
      .def("within_limits", [](const ArmModel& a, const py::object& q) {
        DoubleArray qa = DoubleArray::ensure(q);
        if (!qa) throw py::type_error("expected q as a (6,) array of numbers");
        if (qa.ndim() != 1 || qa.shape(0) != kDof) bad_shape("q", "(6,)", qa);
        return a.within_limits(Eigen::Map<const JointVector>(qa.data()));
      }, py::arg("q"), "Whether q is finite and within the joint limits.")
      .def("__repr__", [](const ArmModel& a) {
        return "ArmModel(" + a.name() + ", " + std::to_string(a.capsules().size()) + " capsules)";
      });
}

}  // namespace

void init_robot(py::module_& m) {
  py::class_<IkResult>(m, "IkResult", "Outcome of ArmModel.ik.")
      .def_readonly("q", &IkResult::q, "Final joint configuration (6,), within the joint limits.")
      .def_readonly("success", &IkResult::success, "Whether both errors are within tolerance.")
      .def_readonly("position_error", &IkResult::position_error, "Final position error (m).")
      .def_readonly("orientation_error", &IkResult::orientation_error, "Final orientation error (rad).")
      .def_readonly("iterations", &IkResult::iterations, "Iterations used.")
      .def("__repr__", [](const IkResult& r) {
        return "IkResult(success=" + std::string(r.success ? "True" : "False") +
               ", position_error=" + std::to_string(r.position_error) +
               ", orientation_error=" + std::to_string(r.orientation_error) + ")";
      });

  py::class_<ArmModel> arm_model(m, "ArmModel",
                       "An arm type: kinematic chain, joint limits, home, reference points and "
                       "capsule collision model. Poses are [x, y, z, qx, qy, qz, qw].");
  define_arm_model_properties(arm_model);
  define_arm_model_queries(arm_model);
}

}  // namespace armada::bindings
