// The native backend: structure-of-arrays capsules, a two-level broad phase (static base
// distance, then arm and capsule bounding boxes) and a vectorised segment-distance kernel.
#include <algorithm>
#include <cmath>
#include <limits>

#include "collision/backends.hpp"

namespace armada::detail {
namespace {

class NativeChecker final : public CollisionChecker {
 public:
  explicit NativeChecker(const Team& team)
      : CollisionChecker(team), caps_(team), scratch_(team.model()) {
    const int n = team.size(), C = caps_.per_arm;
    const size_t total = static_cast<size_t>(n) * C;
    for (auto* v : {&lox_, &loy_, &loz_, &hix_, &hiy_, &hiz_}) v->assign(total, 0.0);
    arm_lo_.assign(n, Vec3::Zero());
    arm_hi_.assign(n, Vec3::Zero());
    for (int arm = 0; arm < n; ++arm) {
      for (auto [a, b] : caps_.self_pairs) {
        self_i_.push_back(arm * C + a);
        self_j_.push_back(arm * C + b);
      }
      for (int g : caps_.ground_capsules) ground_.push_back(arm * C + g);
    }
    all_i_ = self_i_;
    all_j_ = self_j_;
    for (auto [p, q] : caps_.arm_pairs) {
      for (int a = 0; a < C; ++a) {
        for (int b = 0; b < C; ++b) {
          all_i_.push_back(p * C + a);
          all_j_.push_back(q * C + b);
        }
      }
    }
    buf_i_.resize(static_cast<size_t>(C) * C);
    buf_j_.resize(buf_i_.size());
    hits_.resize(std::max(all_i_.size(), buf_i_.size()));
    side_a_.resize(C);
    side_b_.resize(C);
  }

  const char* backend() const override { return "native"; }

  bool in_collision(const TeamConfiguration& Q) override {
    ++checks_;
    update(Q);
    if (ground_any()) return true;
    if (pairs_any(self_i_.data(), self_j_.data(), static_cast<int>(self_i_.size()))) return true;
    for (auto [p, q] : caps_.arm_pairs) {
      const int m = gather_arm_pair(p, q);
      if (m > 0 && pairs_any(buf_i_.data(), buf_j_.data(), m)) return true;
    }
    return false;
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_;
    update(Q);
    const int C = caps_.per_arm;
    colliding.assign(team_.size(), 0);
    for (int k : ground_) {
      if (ground_gap(k) < 0) colliding[k / C] = 1;
    }
    const int ms = static_cast<int>(self_i_.size());
    pairs_flags(self_i_.data(), self_j_.data(), ms);
    for (int k = 0; k < ms; ++k) {
      if (hits_[k]) colliding[self_i_[k] / C] = 1;
    }
    for (auto [p, q] : caps_.arm_pairs) {
      const int m = gather_arm_pair(p, q);
      pairs_flags(buf_i_.data(), buf_j_.data(), m);
      for (int k = 0; k < m; ++k) {
        if (hits_[k]) colliding[p] = colliding[q] = 1;
      }
    }
    return std::any_of(colliding.begin(), colliding.end(), [](char c) { return c != 0; });
  }

  double min_distance(const TeamConfiguration& Q) override {
    ++checks_;
    update(Q);
    double best = std::numeric_limits<double>::infinity();
    for (int k : ground_) best = std::min(best, ground_gap(k));
    const int self_count = static_cast<int>(self_i_.size());
    best = std::min(best, pairs_min_distance(all_i_.data(), all_j_.data(), self_count));
    // Disjoint boxes bound the separation from below by their gap, so an arm pair whose boxes
    // are farther apart than the best distance so far cannot lower it. Overlapping boxes bound
    // nothing (the capsules may interpenetrate), so such pairs are always computed.
    const int block = caps_.per_arm * caps_.per_arm;
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      const Vec3 gap = (arm_lo_[p] - arm_hi_[q]).cwiseMax(arm_lo_[q] - arm_hi_[p]).cwiseMax(0.0);
      const double lower_bound = gap.norm();
      if (lower_bound > 0 && lower_bound >= best) continue;
      const size_t offset = static_cast<size_t>(self_count) + a * block;
      best = std::min(best, pairs_min_distance(all_i_.data() + offset, all_j_.data() + offset, block));
    }
    return best;
  }

 private:
  struct Caps {
    const double *ax, *ay, *az, *bx, *by, *bz, *r;
  };
  Caps view() const {
    return {caps_.ax.data(), caps_.ay.data(), caps_.az.data(), caps_.bx.data(),
            caps_.by.data(), caps_.bz.data(), caps_.r.data()};
  }

  // World capsules, then the capsule and arm bounding boxes of the broad phase.
  void update(const TeamConfiguration& Q) {
    caps_.update(team_, Q, scratch_);
    const int C = caps_.per_arm;
    const size_t total = caps_.r.size();
    for (size_t k = 0; k < total; ++k) {
      const double rad = caps_.r[k];
      lox_[k] = std::min(caps_.ax[k], caps_.bx[k]) - rad;
      loy_[k] = std::min(caps_.ay[k], caps_.by[k]) - rad;
      loz_[k] = std::min(caps_.az[k], caps_.bz[k]) - rad;
      hix_[k] = std::max(caps_.ax[k], caps_.bx[k]) + rad;
      hiy_[k] = std::max(caps_.ay[k], caps_.by[k]) + rad;
      hiz_[k] = std::max(caps_.az[k], caps_.bz[k]) + rad;
    }
    for (int arm = 0; arm < team_.size(); ++arm) {
      Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
      for (int c = 0; c < C; ++c) {
        const size_t k = static_cast<size_t>(arm) * C + c;
        lo = lo.cwiseMin(Vec3(lox_[k], loy_[k], loz_[k]));
        hi = hi.cwiseMax(Vec3(hix_[k], hiy_[k], hiz_[k]));
      }
      arm_lo_[arm] = lo;
      arm_hi_[arm] = hi;
    }
  }

  double ground_gap(int k) const {
    return std::min(caps_.az[k], caps_.bz[k]) - caps_.r[k] - caps_.ground_height;
  }

  bool ground_any() const {
    int hit = 0;
    const int m = static_cast<int>(ground_.size());
    const int* G = ground_.data();
    const double *az = caps_.az.data(), *bz = caps_.bz.data(), *r = caps_.r.data();
    const double h = caps_.ground_height;
#pragma omp simd reduction(| : hit)
    for (int k = 0; k < m; ++k) {
      const int i = G[k];
      hit |= (std::min(az[i], bz[i]) - r[i] < h);
    }
    return hit != 0;
  }

  bool box_overlap(size_t k, const Vec3& lo, const Vec3& hi) const {
    return lox_[k] <= hi.x() && hix_[k] >= lo.x() && loy_[k] <= hi.y() && hiy_[k] >= lo.y() &&
           loz_[k] <= hi.z() && hiz_[k] >= lo.z();
  }

  // Fills buf_i_/buf_j_ with the capsule pairs of arms p and q whose boxes overlap the other
  // arm's box; returns the count (0 when the arms' boxes are disjoint).
  int gather_arm_pair(int p, int q) {
    const Vec3 &plo = arm_lo_[p], &phi = arm_hi_[p], &qlo = arm_lo_[q], &qhi = arm_hi_[q];
    if ((plo.array() > qhi.array()).any() || (qlo.array() > phi.array()).any()) return 0;
    const int C = caps_.per_arm;
    int na = 0, nb = 0;
    for (int c = 0; c < C; ++c) {
      if (box_overlap(static_cast<size_t>(p) * C + c, qlo, qhi)) side_a_[na++] = p * C + c;
      if (box_overlap(static_cast<size_t>(q) * C + c, plo, phi)) side_b_[nb++] = q * C + c;
    }
    int m = 0;
    for (int a = 0; a < na; ++a) {
      for (int b = 0; b < nb; ++b) {
        const size_t i = side_a_[a], j = side_b_[b];
        if (lox_[i] <= hix_[j] && hix_[i] >= lox_[j] && loy_[i] <= hiy_[j] && hiy_[i] >= loy_[j] &&
            loz_[i] <= hiz_[j] && hiz_[i] >= loz_[j]) {
          buf_i_[m] = side_a_[a];
          buf_j_[m] = side_b_[b];
          ++m;
        }
      }
    }
    return m;
  }

  bool pairs_any(const int* I, const int* J, int m) const {
    const Caps c = view();
    int hit = 0;
#pragma omp simd reduction(| : hit)
    for (int k = 0; k < m; ++k) {
      const int i = I[k], j = J[k];
      const double d2 = segment_distance_squared(c.ax[i], c.ay[i], c.az[i], c.bx[i], c.by[i], c.bz[i],
                                                 c.ax[j], c.ay[j], c.az[j], c.bx[j], c.by[j], c.bz[j]);
      const double rr = c.r[i] + c.r[j];
      hit |= d2 < rr * rr;
    }
    return hit != 0;
  }

  double pairs_min_distance(const int* I, const int* J, int m) const {
    const Caps c = view();
    double best = std::numeric_limits<double>::infinity();
#pragma omp simd reduction(min : best)
    for (int k = 0; k < m; ++k) {
      const int i = I[k], j = J[k];
      const double d2 = segment_distance_squared(c.ax[i], c.ay[i], c.az[i], c.bx[i], c.by[i], c.bz[i],
                                                 c.ax[j], c.ay[j], c.az[j], c.bx[j], c.by[j], c.bz[j]);
      best = std::min(best, std::sqrt(d2) - c.r[i] - c.r[j]);
    }
    return best;
  }

  void pairs_flags(const int* I, const int* J, int m) {
    const Caps c = view();
    char* hits = hits_.data();
#pragma omp simd
    for (int k = 0; k < m; ++k) {
      const int i = I[k], j = J[k];
      const double d2 = segment_distance_squared(c.ax[i], c.ay[i], c.az[i], c.bx[i], c.by[i], c.bz[i],
                                                 c.ax[j], c.ay[j], c.az[j], c.bx[j], c.by[j], c.bz[j]);
      const double rr = c.r[i] + c.r[j];
      hits[k] = d2 < rr * rr;
    }
  }

  TeamCapsules caps_;
  ArmData scratch_;
  std::vector<double> lox_, loy_, loz_, hix_, hiy_, hiz_;
  std::vector<Vec3> arm_lo_, arm_hi_;
  std::vector<int> self_i_, self_j_, ground_, all_i_, all_j_, buf_i_, buf_j_, side_a_, side_b_;
  std::vector<char> hits_;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_native_checker(const Team& team) {
  return std::make_unique<NativeChecker>(team);
}

}  // namespace armada::detail
