// The Bullet backend: the same capsules as btCapsuleShapeZ objects in a btCollisionWorld with a
// dynamic-AABB-tree broad phase and the pair filter as an overlap filter callback.
#include <btBulletCollisionCommon.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpaPenetrationDepthSolver.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkPairDetector.h>
#include <BulletCollision/NarrowPhaseCollision/btPointCollector.h>
#include <BulletCollision/NarrowPhaseCollision/btVoronoiSimplexSolver.h>

#include <cmath>
#include <limits>

#include "collision/backends.hpp"

namespace armada::detail {
namespace {

constexpr int kGroundIndex = -1;

class BulletChecker final : public CollisionChecker, public btOverlapFilterCallback {
 public:
  explicit BulletChecker(const Team& team)
      : CollisionChecker(team),
        caps_(team),
        scratch_(team.model()),
        dispatcher_(&config_),
        world_(&dispatcher_, &broadphase_, &config_) {
    const int n = team.size(), C = caps_.per_arm;
    const auto& specs = team.model().capsules();
    for (int c = 0; c < C; ++c) {
      const double len = (specs[c].b - specs[c].a).norm();
      if (len > 1e-9) {
        shapes_.push_back(std::make_unique<btCapsuleShapeZ>(specs[c].radius, len));
      } else {
        shapes_.push_back(std::make_unique<btSphereShape>(specs[c].radius));
      }
    }
    const int total = n * C;
    for (int k = 0; k < total; ++k) {
      objects_.push_back(std::make_unique<btCollisionObject>());
      objects_.back()->setCollisionShape(shapes_[k % C].get());
      objects_.back()->setUserIndex(k);
    }
    ground_shape_ = std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), caps_.ground_height);
    ground_.setCollisionShape(ground_shape_.get());
    ground_.setUserIndex(kGroundIndex);
    world_.getPairCache()->setOverlapFilterCallback(this);
    allowed_.assign(static_cast<size_t>(total) * total, 0);
    ground_allowed_.assign(total, 0);
    for (int arm = 0; arm < n; ++arm) {
      for (auto [a, b] : caps_.self_pairs) allow(arm * C + a, arm * C + b);
      for (int g : caps_.ground_capsules) ground_allowed_[arm * C + g] = 1;
    }
    for (auto [p, q] : caps_.arm_pairs) {
      for (int a = 0; a < C; ++a) {
        for (int b = 0; b < C; ++b) allow(p * C + a, q * C + b);
      }
    }
    // The pair filter must be in place before any object is added: the broad phase finds the
    // overlaps of a new proxy immediately and keeps them while the boxes overlap.
    for (auto& o : objects_) world_.addCollisionObject(o.get());
    world_.addCollisionObject(&ground_);
  }

  ~BulletChecker() override {
    for (auto& o : objects_) world_.removeCollisionObject(o.get());
    world_.removeCollisionObject(&ground_);
  }

  const char* backend() const override { return "bullet"; }

  // btOverlapFilterCallback: only pairs the model allows reach the narrow phase.
  bool needBroadphaseCollision(btBroadphaseProxy* p0, btBroadphaseProxy* p1) const override {
    const int i = static_cast<btCollisionObject*>(p0->m_clientObject)->getUserIndex();
    const int j = static_cast<btCollisionObject*>(p1->m_clientObject)->getUserIndex();
    if (i == kGroundIndex) return j != kGroundIndex && ground_allowed_[j];
    if (j == kGroundIndex) return ground_allowed_[i] != 0;
    return allowed_[static_cast<size_t>(i) * objects_.size() + j] != 0;
  }

  bool in_collision(const TeamConfiguration& Q) override {
    std::vector<char>& flags = flags_;
    return colliding_arms(Q, flags);
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_;
    update(Q);
    world_.performDiscreteCollisionDetection();
    colliding.assign(team_.size(), 0);
    bool any = false;
    const int C = caps_.per_arm;
    for (int m = 0; m < dispatcher_.getNumManifolds(); ++m) {
      btPersistentManifold* manifold = dispatcher_.getManifoldByIndexInternal(m);
      bool touching = false;
      for (int c = 0; c < manifold->getNumContacts(); ++c) {
        touching |= manifold->getContactPoint(c).getDistance() < 0;
      }
      if (touching) {
        any = true;
        const int i = manifold->getBody0()->getUserIndex(), j = manifold->getBody1()->getUserIndex();
        if (i >= 0) colliding[i / C] = 1;
        if (j >= 0) colliding[j / C] = 1;
      }
      manifold->clearManifold();  // every query is independent: drop persistent contacts
    }
    return any;
  }

  double min_distance(const TeamConfiguration& Q) override { return distance(Q, false); }
  double arm_distance(const TeamConfiguration& Q) override { return distance(Q, true); }

 private:
  // min_distance, or with arms_only arm_distance (no self pairs, no ground).
  double distance(const TeamConfiguration& Q, bool arms_only) {
    ++checks_;
    update(Q);
    double best = std::numeric_limits<double>::infinity();
    const int total = static_cast<int>(objects_.size()), C = caps_.per_arm;
    for (int i = 0; i < total; ++i) {
      if (!arms_only && ground_allowed_[i]) {
        // Lowest point of the shape (its support point along -z, margin included).
        const btConvexShape* s = static_cast<const btConvexShape*>(objects_[i]->getCollisionShape());
        const btTransform& T = objects_[i]->getWorldTransform();
        const btVector3 down = T.getBasis().transpose() * btVector3(0, 0, -1);
        const btVector3 low = T * s->localGetSupportingVertex(down);
        best = std::min(best, static_cast<double>(low.z()) - caps_.ground_height);
      }
      for (int j = arms_only ? (i / C + 1) * C : i + 1; j < total; ++j) {
        if (!allowed_[static_cast<size_t>(i) * total + j]) continue;
        best = std::min(best, pair_distance(*objects_[i], *objects_[j]));
      }
    }
    return best;
  }

  static double pair_distance(const btCollisionObject& a, const btCollisionObject& b) {
    btVoronoiSimplexSolver simplex;
    btGjkEpaPenetrationDepthSolver epa;
    btGjkPairDetector gjk(static_cast<const btConvexShape*>(a.getCollisionShape()),
                          static_cast<const btConvexShape*>(b.getCollisionShape()), &simplex, &epa);
    btGjkPairDetector::ClosestPointInput input;
    input.m_transformA = a.getWorldTransform();
    input.m_transformB = b.getWorldTransform();
    btPointCollector out;
    gjk.getClosestPoints(input, out, nullptr);
    return out.m_hasResult ? static_cast<double>(out.m_distance) : std::numeric_limits<double>::infinity();
  }

  void allow(int i, int j) {
    const size_t total = objects_.size();
    allowed_[i * total + j] = allowed_[j * total + i] = 1;
  }

  void update(const TeamConfiguration& Q) {
    caps_.update(team_, Q, scratch_);
    for (size_t k = 0; k < objects_.size(); ++k) {
      const Vec3 a(caps_.ax[k], caps_.ay[k], caps_.az[k]), b(caps_.bx[k], caps_.by[k], caps_.bz[k]);
      const Vec3 d = b - a, mid = 0.5 * (a + b);
      Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
      if (d.norm() > 1e-12) q = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), d);
      btTransform T;
      T.setOrigin(btVector3(mid.x(), mid.y(), mid.z()));
      T.setRotation(btQuaternion(q.x(), q.y(), q.z(), q.w()));
      objects_[k]->setWorldTransform(T);
    }
    world_.updateAabbs();
  }

  TeamCapsules caps_;
  ArmData scratch_;
  btDefaultCollisionConfiguration config_;
  btCollisionDispatcher dispatcher_;
  btDbvtBroadphase broadphase_;
  btCollisionWorld world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btCollisionObject>> objects_;
  std::unique_ptr<btStaticPlaneShape> ground_shape_;
  btCollisionObject ground_;
  std::vector<char> allowed_, ground_allowed_, flags_;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_bullet_checker(const Team& team) {
  return std::make_unique<BulletChecker>(team);
}

}  // namespace armada::detail
