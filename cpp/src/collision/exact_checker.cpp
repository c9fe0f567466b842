// The exact backend, the reference geometry: the model's convex polytopes (for the UR5, the
// meshes' convex hulls with PyBullet's 1 mm margin and the ee_link box), as btConvexHullShape
// objects with that margin, and Bullet's GJK / EPA pair detector, as PyBullet collides them.
// Every self pair of the model (for the UR5 the original's 21), the ground plane and every pair
// of links of arms that may interact are tested; a bounding sphere per link skips the pairs
// that are certainly apart. No capsule is involved.
#include <btBulletCollisionCommon.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpaPenetrationDepthSolver.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkPairDetector.h>
#include <BulletCollision/NarrowPhaseCollision/btPointCollector.h>
#include <BulletCollision/NarrowPhaseCollision/btVoronoiSimplexSolver.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "collision/backends.hpp"
#include "collision/convex_distance.hpp"

namespace armada::detail {
namespace {

btTransform to_bullet(const Transform& T) {
  btTransform out;
  out.setBasis(btMatrix3x3(T.R(0, 0), T.R(0, 1), T.R(0, 2), T.R(1, 0), T.R(1, 1), T.R(1, 2), T.R(2, 0), T.R(2, 1),
                           T.R(2, 2)));
  out.setOrigin(btVector3(T.t.x(), T.t.y(), T.t.z()));
  return out;
}

class ExactChecker final : public CollisionChecker {
 public:
  explicit ExactChecker(const Team& team) : CollisionChecker(team), caps_(team) {
    const ArmModel& m = team.model();
    if (m.convexes().empty()) {
      throw std::invalid_argument("the exact collision backend needs the model's convex polytopes, and model '" + m.name() +
                                  "' has none");
    }
    for (const ConvexSpec& c : m.convexes()) {
      auto shape = std::make_unique<btConvexHullShape>();
      for (const Vec3& v : c.vertices) shape->addPoint(btVector3(v.x(), v.y(), v.z()), false);
      shape->recalcLocalAabb();
      shape->setMargin(c.margin);
      shapes_.push_back(std::move(shape));
    }
    const auto& ex = m.ground_excluded();
    for (size_t a = 0; a < m.convexes().size(); ++a) {
      if (std::find(ex.begin(), ex.end(), m.convexes()[a].frame) == ex.end()) ground_.push_back(static_cast<int>(a));
    }
    for (auto [fa, fb] : m.self_collision_pairs()) self_pairs_.emplace_back(m.convex_of_frame(fa), m.convex_of_frame(fb));
    frames_.assign(team.size(), ArmData(m));
  }

  const char* backend() const override { return "exact"; }

  bool in_collision(const TeamConfiguration& Q) override {
    ++checks_, ++exact_queries_, ++gjk_queries_;
    update(Q);
    for (int arm = 0; arm < team_.size(); ++arm) {
      if (arm_hit(arm)) return true;
    }
    for (auto [p, q] : caps_.arm_pairs) {
      if (arms_hit(p, q)) return true;
    }
    return false;
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_, ++exact_queries_, ++gjk_queries_;
    update(Q);
    colliding.assign(team_.size(), 0);
    for (int arm = 0; arm < team_.size(); ++arm) colliding[arm] = arm_hit(arm);
    for (auto [p, q] : caps_.arm_pairs) {
      if (colliding[p] && colliding[q]) continue;
      if (arms_hit(p, q)) colliding[p] = colliding[q] = 1;
    }
    return std::any_of(colliding.begin(), colliding.end(), [](char c) { return c != 0; });
  }

  double min_distance(const TeamConfiguration& Q) override { return distance(Q, false); }
  double arm_distance(const TeamConfiguration& Q) override { return distance(Q, true); }

 private:
  // min_distance, or with arms_only arm_distance (no self pairs, no ground).
  double distance(const TeamConfiguration& Q, bool arms_only) {
    ++checks_, ++exact_queries_, ++gjk_queries_;
    update(Q);
    struct Candidate {
      double bound;
      int p, a, q, b;
    };
    std::vector<Candidate> cand;
    double best = std::numeric_limits<double>::infinity();
    for (int arm = 0; arm < team_.size() && !arms_only; ++arm) {
      for (int g : ground_) best = std::min(best, ground_distance(arm, g));
      for (auto [a, b] : self_pairs_) cand.push_back({sphere_gap(arm, a, arm, b), arm, a, arm, b});
    }
    const int K = static_cast<int>(shapes_.size());
    for (auto [p, q] : caps_.arm_pairs) {
      for (int a = 0; a < K; ++a) {
        for (int b = 0; b < K; ++b) cand.push_back({sphere_gap(p, a, q, b), p, a, q, b});
      }
    }
    // The bounding spheres' gap bounds a pair's signed distance from below.
    std::sort(cand.begin(), cand.end(), [](const Candidate& x, const Candidate& y) { return x.bound < y.bound; });
    for (const Candidate& c : cand) {
      if (c.bound >= best) break;
      best = std::min(best, pair_distance(c.p, c.a, c.q, c.b));
    }
    return best;
  }

  const ConvexSpec& spec(int k) const { return team_.model().convexes()[k]; }
  const Transform& pose(int arm, int k) const { return frames_[arm].frames[spec(k).frame]; }

  void update(const TeamConfiguration& Q) {
    check_team_configuration(team_.size(), Q);
    for (int arm = 0; arm < team_.size(); ++arm) {
      forward_kinematics(team_.model(), team_.base(arm), Q.row(arm).transpose(), frames_[arm],
                         team_.model().collision_frame_count());
    }
  }

  double ground_distance(int arm, int k) const {
    return convex_height_above(spec(k), pose(arm, k), caps_.ground_height);
  }

  // Distance between the bounding spheres of polytope a of arm p and b of arm q.
  double sphere_gap(int p, int a, int q, int b) const {
    const Vec3 ca = pose(p, a).apply(spec(a).box_centre), cb = pose(q, b).apply(spec(b).box_centre);
    return (ca - cb).norm() - spec(a).bound_radius - spec(b).bound_radius;
  }

  // Bullet's signed distance of polytope a of arm p and b of arm q, margins included.
  double pair_distance(int p, int a, int q, int b) const {
    btVoronoiSimplexSolver simplex;
    btGjkEpaPenetrationDepthSolver epa;
    btGjkPairDetector gjk(shapes_[a].get(), shapes_[b].get(), &simplex, &epa);
    btGjkPairDetector::ClosestPointInput input;
    input.m_transformA = to_bullet(pose(p, a));
    input.m_transformB = to_bullet(pose(q, b));
    btPointCollector out;
    gjk.getClosestPoints(input, out, nullptr);
    return out.m_hasResult ? static_cast<double>(out.m_distance) : std::numeric_limits<double>::infinity();
  }

  bool pair_hit(int p, int a, int q, int b) const {
    return sphere_gap(p, a, q, b) <= 0 && pair_distance(p, a, q, b) <= 0;
  }

  bool arm_hit(int arm) const {
    for (int g : ground_) {
      if (ground_distance(arm, g) <= 0) return true;
    }
    for (auto [a, b] : self_pairs_) {
      if (pair_hit(arm, a, arm, b)) return true;
    }
    return false;
  }

  bool arms_hit(int p, int q) const {
    const int K = static_cast<int>(shapes_.size());
    for (int a = 0; a < K; ++a) {
      for (int b = 0; b < K; ++b) {
        if (pair_hit(p, a, q, b)) return true;
      }
    }
    return false;
  }

  TeamCapsules caps_;  // the arm pairs and ground height
  std::vector<std::unique_ptr<btConvexHullShape>> shapes_;  // one per polytope of the model
  std::vector<int> ground_;                                 // polytopes tested against the ground
  std::vector<std::pair<int, int>> self_pairs_;             // polytope pairs tested for self collision
  std::vector<ArmData> frames_;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_exact_checker(const Team& team) {
  return std::make_unique<ExactChecker>(team);
}

}  // namespace armada::detail
