#include "armada/robot/arm_model.hpp"

#include "robot/fast_sincos.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace armada {

namespace detail {
// Defined in the generated ur5_model_text.cpp: the text of configs/robot/ur5.yaml.
extern const char* const kUr5ModelYaml;
}  // namespace detail

namespace {

[[noreturn]] void fail(const std::string& what) {
  throw std::invalid_argument("robot model: " + what);
}

// The [link, link] pairs of a YAML list as frame index pairs.
std::vector<std::pair<int, int>> read_link_pairs(const ArmModel& m, const YAML::Node& list, const std::string& what) {
  std::vector<std::pair<int, int>> out;
  for (const auto& p : list) {
    const int a = m.frame_index(p[0].as<std::string>()), b = m.frame_index(p[1].as<std::string>());
    if (a < 0 || b < 0) fail(what + " names an unknown link");
    out.emplace_back(a, b);
  }
  return out;
}

// A symmetric n x n flag matrix with the given pairs set.
std::vector<char> pair_matrix(const std::vector<std::pair<int, int>>& pairs, size_t n) {
  std::vector<char> out(n * n, 0);
  for (auto [a, b] : pairs) out[a * n + b] = out[b * n + a] = 1;
  return out;
}

Vec3 read_vec3(const YAML::Node& node, const std::string& what) {
  if (!node || !node.IsSequence() || node.size() != 3) fail("expected 3 numbers for " + what);
  return {node[0].as<double>(), node[1].as<double>(), node[2].as<double>()};
}

}  // namespace

ArmModel ArmModel::from_yaml_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("robot model: cannot open " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return from_yaml_string(ss.str());
}

ArmModel ArmModel::from_yaml_string(const std::string& text) {
  ArmModel m;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(std::string("invalid YAML: ") + e.what());
  }
  try {
    m.name_ = root["name"].as<std::string>("arm");
    if (!root["root"]) fail("expected a 'root' frame name");
    FrameSpec base;
    base.name = root["root"].as<std::string>();
    m.frames_.push_back(base);
    const YAML::Node joints = root["joints"];
    if (!joints || !joints.IsSequence() || joints.size() != kDof) {
      fail("expected " + std::to_string(kDof) + " revolute joints");
    }
    for (const auto& j : joints) {
      FrameSpec f;
      f.name = j["child"].as<std::string>();
      f.parent = m.frame_index(j["parent"].as<std::string>());
      if (f.parent < 0) fail("joint " + j["name"].as<std::string>() + " has an unknown parent");
      f.joint = static_cast<int>(m.joints_.size());
      f.origin = {rpy_to_matrix(read_vec3(j["rpy"], "rpy")), read_vec3(j["xyz"], "xyz")};
      f.axis = read_vec3(j["axis"], "axis");
      if (f.axis.norm() < 1e-9) fail("joint axis of zero length");
      f.axis.normalize();
      JointSpec js;
      js.name = j["name"].as<std::string>();
      js.frame = static_cast<int>(m.frames_.size());
      js.lower = j["lower"].as<double>();
      js.upper = j["upper"].as<double>();
      js.velocity = j["velocity"].as<double>();
      if (!(js.lower < js.upper) || !(js.velocity > 0)) fail("joint " + js.name + " has bad limits");
      m.frames_.push_back(f);
      m.joints_.push_back(js);
    }
    for (const auto& fx : root["fixed_frames"]) {
      FrameSpec f;
      f.name = fx["name"].as<std::string>();
      f.parent = m.frame_index(fx["parent"].as<std::string>());
      if (f.parent < 0) fail("fixed frame " + f.name + " has an unknown parent");
      f.origin = {rpy_to_matrix(read_vec3(fx["rpy"], "rpy")), read_vec3(fx["xyz"], "xyz")};
      m.frames_.push_back(f);
    }
    const YAML::Node home = root["home"];
    if (!home || home.size() != kDof) fail("expected 6 numbers for home");
    for (int i = 0; i < kDof; ++i) m.home_[i] = home[i].as<double>();
    m.end_effector_ = m.frame_index(root["end_effector"].as<std::string>());
    if (m.end_effector_ < 0) fail("unknown end_effector frame");
    for (const auto& r : root["reference_points"]) {
      ReferencePoint p;
      p.frame = m.frame_index(r["frame"].as<std::string>());
      if (p.frame < 0) fail("unknown reference point frame " + r["frame"].as<std::string>());
      p.offset = read_vec3(r["offset"], "reference point offset");
      m.reference_points_.push_back(p);
    }
    const YAML::Node col = root["collision"];
    if (!col) fail("expected a 'collision' section");
    for (const auto& c : col["capsules"]) {
      CapsuleSpec cs;
      cs.frame = m.frame_index(c["link"].as<std::string>());
      if (cs.frame < 0) fail("capsule on unknown link " + c["link"].as<std::string>());
      cs.a = read_vec3(c["a"], "capsule a");
      cs.b = read_vec3(c["b"], "capsule b");
      cs.radius = c["radius"].as<double>();
      if (!(cs.radius > 0)) fail("capsule radius must be positive");
      m.capsules_.push_back(cs);
    }
    if (m.capsules_.empty()) fail("expected at least one capsule");
    for (const auto& c : col["convex"]) {
      ConvexSpec cs;
      const std::string link = c["link"].as<std::string>();
      cs.frame = m.frame_index(link);
      if (cs.frame < 0) fail("convex polytope on unknown link " + link);
      for (const auto& v : c["vertices"]) cs.vertices.push_back(read_vec3(v, "convex vertex of " + link));
      const int nv = static_cast<int>(cs.vertices.size());
      if (nv < 4) fail("expected at least 4 vertices for the convex polytope of " + link);
      for (const auto& t : c["triangles"]) {
        if (!t.IsSequence() || t.size() != 3) fail("expected 3 vertex indices per triangle of " + link);
        std::array<int, 3> tri{t[0].as<int>(), t[1].as<int>(), t[2].as<int>()};
        for (int i : tri) {
          if (i < 0 || i >= nv) fail("triangle of " + link + " indexes vertex " + std::to_string(i) + " of " + std::to_string(nv));
        }
        cs.triangles.push_back(tri);
      }
      if (cs.triangles.size() < 4) fail("expected at least 4 triangles for the convex polytope of " + link);
      cs.margin = c["margin"].as<double>(0.0);
      if (!(cs.margin >= 0) || !std::isfinite(cs.margin)) fail("convex margin of " + link + " must be >= 0");
      for (const auto& v : cs.vertices) {
        if (!v.allFinite()) fail("convex vertex of " + link + " is not finite");
      }
      m.convexes_.push_back(std::move(cs));
    }
    m.excluded_pairs_ = read_link_pairs(m, col["excluded_pairs"], "excluded pair");
    m.never_in_contact_ = read_link_pairs(m, col["never_in_contact"], "never_in_contact pair");
    m.capsule_excluded_ = read_link_pairs(m, col["capsule_excluded_pairs"], "capsule_excluded_pairs");
    for (const auto& g : col["ground_excluded"]) {
      const int a = m.frame_index(g.as<std::string>());
      if (a < 0) fail("ground_excluded names an unknown link");
      m.ground_excluded_.push_back(a);
    }
    m.ground_height_ = col["ground_height"].as<double>(-0.01);
  } catch (const YAML::Exception& e) {
    fail(std::string("malformed model: ") + e.what());
  }
  m.finalize();
  return m;
}

void ArmModel::finalize() {
  for (int i = 0; i < kDof; ++i) {
    lower_[i] = joints_[i].lower;
    upper_[i] = joints_[i].upper;
    velocity_[i] = joints_[i].velocity;
  }
  std::stable_sort(capsules_.begin(), capsules_.end(),
                   [](const CapsuleSpec& x, const CapsuleSpec& y) { return x.frame < y.frame; });
  for (auto& f : frames_) {
    f.origin_rotation_identity = f.origin.R == Mat3::Identity();
    f.unit_axis = -1;
    for (int k = 0; k < 3; ++k) {
      if (f.axis == Vec3::Unit(k)) f.unit_axis = k;
    }
  }
  collision_frames_ = 0;
  for (const auto& c : capsules_) collision_frames_ = std::max(collision_frames_, c.frame + 1);
  const size_t n = frames_.size();
  std::stable_sort(convexes_.begin(), convexes_.end(),
                   [](const ConvexSpec& x, const ConvexSpec& y) { return x.frame < y.frame; });
  convex_of_frame_.assign(n, -1);
  for (size_t k = 0; k < convexes_.size(); ++k) {
    ConvexSpec& c = convexes_[k];
    if (convex_of_frame_[c.frame] >= 0) fail("two convex polytopes on frame " + frames_[c.frame].name);
    convex_of_frame_[c.frame] = static_cast<int>(k);
    c.compute_derived();
  }
  if (!convexes_.empty()) {
    // The capsules are the polytopes' broad phase: every frame with one has the other.
    for (const auto& cap : capsules_) {
      if (convex_of_frame_[cap.frame] < 0) fail("frame " + frames_[cap.frame].name + " has capsules but no convex polytope");
    }
    for (const auto& c : convexes_) {
      if (std::none_of(capsules_.begin(), capsules_.end(), [&](const CapsuleSpec& cap) { return cap.frame == c.frame; })) {
        fail("frame " + frames_[c.frame].name + " has a convex polytope but no capsule");
      }
    }
  }
  excluded_matrix_ = pair_matrix(excluded_pairs_, n);
  for (size_t i = 0; i < n; ++i) excluded_matrix_[i * n + i] = 1;
  apart_matrix_ = pair_matrix(never_in_contact_, n);
  capsule_excluded_matrix_ = pair_matrix(capsule_excluded_, n);
  self_collision_pairs_.clear();
  for (size_t i = 0; i < convexes_.size(); ++i) {
    for (size_t j = i + 1; j < convexes_.size(); ++j) {
      const int a = convexes_[i].frame, b = convexes_[j].frame;
      if (!excluded_matrix_[a * n + b]) self_collision_pairs_.emplace_back(a, b);
    }
  }
  // FNV-1a over the bytes of the geometry.
  std::uint64_t h = 1469598103934665603ull;
  auto bytes = [&h](const void* p, size_t count) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (size_t i = 0; i < count; ++i) h = (h ^ c[i]) * 1099511628211ull;
  };
  for (const FrameSpec& f : frames_) {
    bytes(&f.parent, sizeof f.parent), bytes(&f.joint, sizeof f.joint);
    bytes(f.origin.R.data(), 9 * sizeof(double)), bytes(f.origin.t.data(), 3 * sizeof(double)), bytes(f.axis.data(), 3 * sizeof(double));
  }
  for (const ConvexSpec& c : convexes_) {
    bytes(&c.frame, sizeof c.frame), bytes(&c.margin, sizeof c.margin);
    for (const Vec3& v : c.vertices) bytes(v.data(), 3 * sizeof(double));
  }
  for (const auto& [a, b] : self_collision_pairs_) bytes(&a, sizeof a), bytes(&b, sizeof b);
  for (const auto& [a, b] : never_in_contact_) bytes(&a, sizeof a), bytes(&b, sizeof b);
  geometry_hash_ = h;
  // Reach bound: distance of each frame's origin from the base is at most the sum of the
  // translations along its chain; a capsule adds its farthest end plus its radius.
  std::vector<double> origin_bound(n, 0.0);
  for (size_t i = 1; i < n; ++i) {
    origin_bound[i] = origin_bound[frames_[i].parent] + frames_[i].origin.t.norm();
  }
  reach_ = 0;
  for (const auto& c : capsules_) {
    reach_ = std::max(reach_, origin_bound[c.frame] + std::max(c.a.norm(), c.b.norm()) + c.radius);
  }
}

void ConvexSpec::compute_derived() {
  normals.clear();
  for (const auto& t : triangles) {
    const Vec3 nrm = (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]);
    normals.push_back(nrm.norm() > 0 ? Vec3(nrm.normalized()) : Vec3::Zero());
  }
  Vec3 lo = vertices[0], hi = vertices[0];
  for (const auto& v : vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  box_centre = 0.5 * (lo + hi);
  box_half = 0.5 * (hi - lo) + Vec3::Constant(margin);
  bound_radius = 0;
  for (const auto& v : vertices) bound_radius = std::max(bound_radius, (v - box_centre).norm());
  bound_radius += margin;
  // The edge graph, and whether climbing it is exact (see `climb`).
  const size_t V = vertices.size();
  std::vector<std::vector<int>> adjacent(V);
  for (const auto& t : triangles) {
    for (int e = 0; e < 3; ++e) {
      const int a = t[e], b = t[(e + 1) % 3];
      if (a < 0 || b < 0 || static_cast<size_t>(a) >= V || static_cast<size_t>(b) >= V) continue;
      adjacent[a].push_back(b), adjacent[b].push_back(a);
    }
  }
  neighbour_start.assign(1, 0);
  neighbours.clear();
  bool every_vertex_on_a_triangle = true;
  for (auto& list : adjacent) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
    every_vertex_on_a_triangle &= !list.empty();
    neighbours.insert(neighbours.end(), list.begin(), list.end());
    neighbour_start.push_back(static_cast<int>(neighbours.size()));
  }
  bool convex = every_vertex_on_a_triangle && V > 16;
  for (size_t t = 0; convex && t < triangles.size(); ++t) {
    if (normals[t].squaredNorm() == 0) continue;
    const Vec3& p = vertices[triangles[t][0]];
    for (const auto& v : vertices) convex &= normals[t].dot(v - p) <= 1e-12;
  }
  climb = convex;
  for (int k = 0; k < 6; ++k) {
    const double sign = k % 2 ? 1.0 : -1.0;
    int best = 0;
    for (size_t i = 1; i < V; ++i) {
      if (sign * vertices[i][k / 2] > sign * vertices[best][k / 2]) best = static_cast<int>(i);
    }
    axis_vertex[k] = best;
  }
  soa_stride = static_cast<int>((vertices.size() + 7) / 8 * 8);
  soa.assign(3 * static_cast<size_t>(soa_stride), 0.0);
  for (int i = 0; i < soa_stride; ++i) {
    const Vec3& v = vertices[static_cast<size_t>(i) < vertices.size() ? i : 0];
    for (int k = 0; k < 3; ++k) soa[static_cast<size_t>(k) * soa_stride + i] = v[k];
  }
}

ArmModel ArmModel::inflated(double margin, bool between_arms_only) const {
  if (!std::isfinite(margin) || margin < 0) {
    throw std::invalid_argument("ArmModel::inflated: expected a finite margin >= 0 m, got " + std::to_string(margin));
  }
  ArmModel out = *this;
  for (auto& c : out.capsules_) c.radius += margin;
  for (auto& c : out.convexes_) c.margin += margin;
  if (between_arms_only) {
    const int n = static_cast<int>(frames_.size());
    out.excluded_pairs_.clear();
    out.ground_excluded_.clear();
    for (int i = 0; i < n; ++i) {
      out.ground_excluded_.push_back(i);
      for (int j = i + 1; j < n; ++j) out.excluded_pairs_.emplace_back(i, j);
    }
    out.never_in_contact_.clear();
    out.capsule_excluded_.clear();
  }
  out.finalize();
  return out;
}

const ArmModel& ArmModel::ur5() {
  static const ArmModel model = from_yaml_string(detail::kUr5ModelYaml);
  return model;
}

int ArmModel::frame_index(const std::string& name) const {
  for (size_t i = 0; i < frames_.size(); ++i) {
    if (frames_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

bool ArmModel::is_capsule_excluded_pair(int a, int b) const {
  return capsule_excluded_matrix_[static_cast<size_t>(a) * frames_.size() + b] != 0;
}

bool ArmModel::is_never_in_contact(int a, int b) const {
  return apart_matrix_[static_cast<size_t>(a) * frames_.size() + b] != 0;
}

bool ArmModel::is_excluded_pair(int a, int b) const {
  return excluded_matrix_[static_cast<size_t>(a) * frames_.size() + b] != 0;
}

bool ArmModel::within_limits(const JointVector& q) const {
  return q.allFinite() && (q.array() >= lower_.array()).all() && (q.array() <= upper_.array()).all();
}

void forward_kinematics(const ArmModel& model, const Transform& base, const JointVector& q,
                        ArmData& data, int frame_count) {
  const auto& frames = model.frames();
  const size_t count = frame_count > 0 ? static_cast<size_t>(frame_count) : frames.size();
  data.frames[0] = base;
  double sines[kDof], cosines[kDof];
  detail::sincos_batch<kDof>(q.data(), sines, cosines);
  Mat3 PR;
  for (size_t i = 1; i < count; ++i) {
    const FrameSpec& f = frames[i];
    const Transform& parent = data.frames[f.parent];
    Transform& out = data.frames[i];
    out.t.noalias() = parent.R * f.origin.t;
    out.t += parent.t;
    if (f.origin_rotation_identity) {
      PR = parent.R;
    } else {
      PR.noalias() = parent.R * f.origin.R;
    }
    if (f.joint < 0) {
      out.R = PR;
    } else if (f.unit_axis >= 0) {
      // Rotation about a unit axis touches only the other two columns.
      const double s = sines[f.joint], c = cosines[f.joint];
      const int ax = f.unit_axis, u = (ax + 1) % 3, v = (ax + 2) % 3;
      out.R.col(ax) = PR.col(ax);
      out.R.col(u) = c * PR.col(u) + s * PR.col(v);
      out.R.col(v) = c * PR.col(v) - s * PR.col(u);
    } else {
      out.R.noalias() = PR * Eigen::AngleAxisd(q[f.joint], f.axis).toRotationMatrix();
    }
  }
}

Pose end_effector_pose(const ArmModel& model, const Transform& base, const JointVector& q) {
  ArmData data(model);
  forward_kinematics(model, base, q, data);
  return transform_to_pose(data.frames[model.end_effector()]);
}

Jacobian end_effector_jacobian(const ArmModel& model, const ArmData& data) {
  Jacobian J = Jacobian::Zero();
  const Vec3 p_ee = data.frames[model.end_effector()].t;
  // Walk from the end effector to the root; every joint on the way contributes a column.
  for (int f = model.end_effector(); f > 0; f = model.frames()[f].parent) {
    const FrameSpec& spec = model.frames()[f];
    if (spec.joint < 0) continue;
    const Vec3 w = data.frames[f].R * spec.axis;
    J.block<3, 1>(0, spec.joint) = w.cross(p_ee - data.frames[f].t);
    J.block<3, 1>(3, spec.joint) = w;
  }
  return J;
}

IkResult inverse_kinematics(const ArmModel& model, const Transform& base, const Pose& target,
                            const JointVector& seed, const IkOptions& options) {
  const Transform goal = pose_to_transform(target);
  ArmData data(model);
  IkResult result;
  result.q = seed.cwiseMax(model.lower()).cwiseMin(model.upper());
  for (int it = 0; it <= options.max_iterations; ++it) {
    forward_kinematics(model, base, result.q, data);
    const Transform& ee = data.frames[model.end_effector()];
    Eigen::Matrix<double, 6, 1> err;
    err.head<3>() = goal.t - ee.t;
    const Eigen::AngleAxisd aa(goal.R * ee.R.transpose());
    err.tail<3>() = aa.axis() * aa.angle();
    result.position_error = err.head<3>().norm();
    result.orientation_error = options.position_only ? 0.0 : std::abs(aa.angle());
    result.iterations = it;
    result.success = result.position_error < options.position_tolerance &&
                     result.orientation_error < options.orientation_tolerance;
    if (result.success || it == options.max_iterations) break;
    const Jacobian J = end_effector_jacobian(model, data);
    const double lambda2 = options.damping * options.damping;
    JointVector dq;
    if (options.position_only) {
      const Eigen::Matrix<double, 3, kDof> Jp = J.topRows<3>();
      const Eigen::Matrix3d A = Jp * Jp.transpose() + lambda2 * Eigen::Matrix3d::Identity();
      dq = Jp.transpose() * A.ldlt().solve(err.head<3>());
    } else {
      const Eigen::Matrix<double, 6, 6> A =
          J * J.transpose() + lambda2 * Eigen::Matrix<double, 6, 6>::Identity();
      dq = J.transpose() * A.ldlt().solve(err);
    }
    const double m = dq.cwiseAbs().maxCoeff();
    if (m > options.max_step) dq *= options.max_step / m;
    result.q = (result.q + dq).cwiseMax(model.lower()).cwiseMin(model.upper());
  }
  return result;
}

}  // namespace armada
