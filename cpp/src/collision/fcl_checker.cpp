// The FCL backend: the same capsules as fcl::Capsuled objects in a dynamic AABB tree, with
// the pair filter applied in the broad-phase callback. For cross-checking and user meshes.
#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <limits>

#include "collision/backends.hpp"

namespace armada::detail {
namespace {

class FclChecker final : public CollisionChecker {
 public:
  explicit FclChecker(const Team& team)
      : CollisionChecker(team), caps_(team), scratch_(team.model()) {
    const int n = team.size(), C = caps_.per_arm;
    const auto& specs = team.model().capsules();
    for (int arm = 0; arm < n; ++arm) {
      for (int c = 0; c < C; ++c) {
        const double len = (specs[c].b - specs[c].a).norm();
        std::shared_ptr<fcl::CollisionGeometryd> geom;
        if (len > 1e-9) {
          geom = std::make_shared<fcl::Capsuled>(specs[c].radius, len);
        } else {
          geom = std::make_shared<fcl::Sphered>(specs[c].radius);
        }
        objects_.push_back(std::make_unique<fcl::CollisionObjectd>(geom));
        objects_.back()->setUserData(reinterpret_cast<void*>(static_cast<intptr_t>(arm * C + c)));
      }
    }
    ground_ = std::make_unique<fcl::CollisionObjectd>(
        std::make_shared<fcl::Halfspaced>(Vec3::UnitZ(), caps_.ground_height));
    // allowed_[i * total + j]: capsules i and j are checked against each other.
    const int total = n * C;
    allowed_.assign(static_cast<size_t>(total) * total, 0);
    for (int arm = 0; arm < n; ++arm) {
      for (auto [a, b] : caps_.self_pairs) allow(arm * C + a, arm * C + b, total);
    }
    for (auto [p, q] : caps_.arm_pairs) {
      for (int a = 0; a < C; ++a) {
        for (int b = 0; b < C; ++b) allow(p * C + a, q * C + b, total);
      }
    }
    std::vector<fcl::CollisionObjectd*> raw;
    for (auto& o : objects_) raw.push_back(o.get());
    manager_.registerObjects(raw);
    manager_.setup();
  }

  const char* backend() const override { return "fcl"; }

  bool in_collision(const TeamConfiguration& Q) override {
    ++checks_;
    update(Q);
    if (ground_hits(nullptr)) return true;
    Query query{this, nullptr, false};
    manager_.collide(&query, &FclChecker::collide_callback);
    return query.hit;
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_;
    update(Q);
    colliding.assign(team_.size(), 0);
    bool any = ground_hits(&colliding);
    Query query{this, &colliding, false};
    manager_.collide(&query, &FclChecker::collide_callback);
    return any || query.hit;
  }

  double min_distance(const TeamConfiguration& Q) override { return distance(Q, false); }
  double arm_distance(const TeamConfiguration& Q) override { return distance(Q, true); }

 private:
  // min_distance, or with arms_only arm_distance (no self pairs, no ground).
  double distance(const TeamConfiguration& Q, bool arms_only) {
    ++checks_;
    update(Q);
    double best = std::numeric_limits<double>::infinity();
    fcl::DistanceRequestd request;
    const int total = static_cast<int>(objects_.size()), C = caps_.per_arm;
    for (int i = 0; i < total; ++i) {
      if (!arms_only && is_ground_capsule(i % C)) {
        // Signed distance to the plane from the capsule's lowest point.
        best = std::min(best, std::min(caps_.az[i], caps_.bz[i]) - caps_.r[i] - caps_.ground_height);
      }
      for (int j = arms_only ? (i / C + 1) * C : i + 1; j < total; ++j) {
        if (!allowed_[static_cast<size_t>(i) * total + j]) continue;
        fcl::DistanceResultd result;
        fcl::distance(objects_[i].get(), objects_[j].get(), request, result);
        best = std::min(best, result.min_distance);
      }
    }
    return best;
  }

  struct Query {
    FclChecker* self;
    std::vector<char>* colliding;  // null: stop at the first collision
    bool hit;
  };

  static bool collide_callback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data) {
    auto* q = static_cast<Query*>(data);
    const int i = static_cast<int>(reinterpret_cast<intptr_t>(o1->getUserData()));
    const int j = static_cast<int>(reinterpret_cast<intptr_t>(o2->getUserData()));
    const size_t total = q->self->objects_.size();
    if (!q->self->allowed_[i * total + j]) return false;
    fcl::CollisionRequestd request;
    fcl::CollisionResultd result;
    if (fcl::collide(o1, o2, request, result) == 0) return false;
    q->hit = true;
    if (q->colliding == nullptr) return true;
    const int C = q->self->caps_.per_arm;
    (*q->colliding)[i / C] = (*q->colliding)[j / C] = 1;
    return false;
  }

  void allow(int i, int j, int total) {
    allowed_[static_cast<size_t>(i) * total + j] = allowed_[static_cast<size_t>(j) * total + i] = 1;
  }

  bool is_ground_capsule(int c) const {
    for (int g : caps_.ground_capsules) {
      if (g == c) return true;
    }
    return false;
  }

  bool ground_hits(std::vector<char>* colliding) {
    const int C = caps_.per_arm;
    bool any = false;
    for (int arm = 0; arm < team_.size(); ++arm) {
      for (int g : caps_.ground_capsules) {
        fcl::CollisionRequestd request;
        fcl::CollisionResultd result;
        if (fcl::collide(objects_[arm * C + g].get(), ground_.get(), request, result) == 0) continue;
        if (colliding == nullptr) return true;
        (*colliding)[arm] = 1;
        any = true;
      }
    }
    return any;
  }

  // Capsule k becomes an FCL capsule along its local z axis, centred between its ends.
  void update(const TeamConfiguration& Q) {
    caps_.update(team_, Q, scratch_);
    for (size_t k = 0; k < objects_.size(); ++k) {
      const Vec3 a(caps_.ax[k], caps_.ay[k], caps_.az[k]), b(caps_.bx[k], caps_.by[k], caps_.bz[k]);
      const Vec3 d = b - a;
      fcl::Transform3d T = fcl::Transform3d::Identity();
      T.translation() = 0.5 * (a + b);
      if (d.norm() > 1e-12) {
        T.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), d).toRotationMatrix();
      }
      objects_[k]->setTransform(T);
      objects_[k]->computeAABB();
    }
    manager_.update();
  }

  TeamCapsules caps_;
  ArmData scratch_;
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> objects_;
  std::unique_ptr<fcl::CollisionObjectd> ground_;
  std::vector<char> allowed_;
  fcl::DynamicAABBTreeCollisionManagerd manager_;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_fcl_checker(const Team& team) {
  return std::make_unique<FclChecker>(team);
}

}  // namespace armada::detail
