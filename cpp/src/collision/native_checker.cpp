// The native backend: structure-of-arrays capsules with each arm's capsules padded to a full
// vector (16 floats on AVX-512); a broad phase in levels (static base distance, arm boxes, a
// capsule's box against the other arm's box, then against each of its capsules' boxes in one
// vector op); a float kernel that tests two capsules against all of an arm's capsules per call
// (contiguous loads, no gathers) with a safety margin; and an exact double check of the few
// pairs the screen passes. in_collision computes arms one at a time and stops at the first
// collision.
#include <algorithm>
#include <cmath>
#include <limits>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

#include "collision/backends.hpp"

namespace armada::detail {
namespace {

// The float screen passes every pair whose float distance is below contact plus this margin.
// Float rounding on coordinates of a few metres is ~1e-6 m, far below it, so no colliding pair
// is screened out; the pairs it passes are decided in double precision.
constexpr float kScreenMargin = 1e-4f;
// Each arm's capsules are padded to a multiple of this many lanes (the AVX-512 float width)
// with points far away, so the kernel never falls back to a scalar remainder loop.
constexpr int kLanes = 16;
// Capsules tested together per kernel call (independent chains for the CPU to overlap);
// capsules_near_arm is written out for exactly this many.
constexpr int kRows = 2;
static_assert(kRows == 2, "capsules_near_arm tests exactly two capsules per call");

class NativeChecker final : public CollisionChecker {
 public:
  explicit NativeChecker(const Team& team)
      : CollisionChecker(team), caps_(team), scratch_(team.model()) {
    const int n = team.size(), C = caps_.per_arm;
    // Float copies, stride_ lanes per arm; the padding lanes are points 10 km away.
    stride_ = (C + kLanes - 1) / kLanes * kLanes;
    for (auto* v : {&fax_, &fay_, &faz_, &fbx_, &fby_, &fbz_, &fr_, &finv_}) {
      v->assign(static_cast<size_t>(n) * stride_, 0.0f);
    }
    // Float capsule boxes per lane (widened by the screening margin); padding lanes are empty.
    for (auto* v : {&flox_, &floy_, &floz_}) v->assign(static_cast<size_t>(n) * stride_, 1e30f);
    for (auto* v : {&fhix_, &fhiy_, &fhiz_}) v->assign(static_cast<size_t>(n) * stride_, -1e30f);
    // Capsule lengths are fixed: their reciprocal squared lengths are computed once.
    const auto& specs = team.model().capsules();
    for (int arm = 0; arm < n; ++arm) {
      for (int c = 0; c < C; ++c) {
        const double len2 = (specs[c].b - specs[c].a).squaredNorm();
        finv_[arm * stride_ + c] = len2 > 1e-12 ? static_cast<float>(1.0 / len2) : 0.0f;
        fr_[arm * stride_ + c] = static_cast<float>(specs[c].radius);
      }
    }
    for (int arm = 0; arm < n; ++arm) {
      for (int c = C; c < stride_; ++c) fax_[arm * stride_ + c] = fbx_[arm * stride_ + c] = 1e4f;
    }
    // self_mask_[i * stride_ + j] = 1 where capsule i is checked against capsule j > i of its arm.
    self_mask_.assign(static_cast<size_t>(C) * stride_, 0);
    for (auto [a, b] : caps_.self_pairs) self_mask_[a * stride_ + b] = 1;
    all_lanes_.assign(stride_, 0);
    for (int c = 0; c < C; ++c) all_lanes_[c] = 1;
    arm_lo_.assign(n, Vec3::Zero());
    arm_hi_.assign(n, Vec3::Zero());
    for (int arm = 0; arm < n; ++arm) {
      for (auto [a, b] : caps_.self_pairs) {
        self_i_.push_back(arm * C + a);
        self_j_.push_back(arm * C + b);
      }
    }
    earlier_arms_.resize(n);
    for (auto [p, q] : caps_.arm_pairs) {
      earlier_arms_[q].push_back(p);
      for (int a = 0; a < C; ++a) {
        for (int b = 0; b < C; ++b) {
          cross_i_.push_back(p * C + a);
          cross_j_.push_back(q * C + b);
        }
      }
    }
  }

  const char* backend() const override { return "native"; }

  bool in_collision(const TeamConfiguration& Q) override {
    ++checks_;
    for (int arm = 0; arm < team_.size(); ++arm) {
      update_arm(arm, Q.row(arm).transpose());
      if (ground_hit(arm) || self_hit(arm)) return true;
      for (int p : earlier_arms_[arm]) {
        if (arms_hit(p, arm)) return true;
      }
    }
    return false;
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_;
    const int n = team_.size();
    for (int arm = 0; arm < n; ++arm) update_arm(arm, Q.row(arm).transpose());
    colliding.assign(n, 0);
    for (int arm = 0; arm < n; ++arm) colliding[arm] = ground_hit(arm) || self_hit(arm);
    for (auto [p, q] : caps_.arm_pairs) {
      if (colliding[p] && colliding[q]) continue;
      if (arms_hit(p, q)) colliding[p] = colliding[q] = 1;
    }
    return std::any_of(colliding.begin(), colliding.end(), [](char c) { return c != 0; });
  }

  double min_distance(const TeamConfiguration& Q) override {
    ++checks_;
    for (int arm = 0; arm < team_.size(); ++arm) update_arm(arm, Q.row(arm).transpose());
    double best = std::numeric_limits<double>::infinity();
    const int C = caps_.per_arm;
    for (int arm = 0; arm < team_.size(); ++arm) {
      for (int g : caps_.ground_capsules) best = std::min(best, ground_gap(arm * C + g));
    }
    best = std::min(best, pairs_min_distance(self_i_.data(), self_j_.data(), static_cast<int>(self_i_.size())));
    // Disjoint boxes bound the separation from below by their gap, so an arm pair whose boxes
    // are farther apart than the best distance so far cannot lower it. Overlapping boxes bound
    // nothing (the capsules may interpenetrate), so such pairs are always computed.
    const int block = C * C;
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      const Vec3 gap = (arm_lo_[p] - arm_hi_[q]).cwiseMax(arm_lo_[q] - arm_hi_[p]).cwiseMax(0.0);
      const double lower_bound = gap.norm();
      if (lower_bound > 0 && lower_bound >= best) continue;
      best = std::min(best, pairs_min_distance(cross_i_.data() + a * block, cross_j_.data() + a * block, block));
    }
    return best;
  }

 private:
  // World capsules of one arm (double and float copies), their boxes and the arm's box.
  void update_arm(int arm, const JointVector& q) {
    caps_.update_arm(team_, arm, q, scratch_);
    const int C = caps_.per_arm;
    const size_t k0 = static_cast<size_t>(arm) * C, f0 = static_cast<size_t>(arm) * stride_;
    const double *ax = caps_.ax.data() + k0, *ay = caps_.ay.data() + k0, *az = caps_.az.data() + k0;
    const double *bx = caps_.bx.data() + k0, *by = caps_.by.data() + k0, *bz = caps_.bz.data() + k0;
    float *fax = fax_.data() + f0, *fay = fay_.data() + f0, *faz = faz_.data() + f0;
    float *fbx = fbx_.data() + f0, *fby = fby_.data() + f0, *fbz = fbz_.data() + f0;
    float *lox = flox_.data() + f0, *loy = floy_.data() + f0, *loz = floz_.data() + f0;
    float *hix = fhix_.data() + f0, *hiy = fhiy_.data() + f0, *hiz = fhiz_.data() + f0;
    const float* fr = fr_.data() + f0;  // the fixed radii
    // Boxes widened by the screening margin, so float rounding can only make them larger.
#pragma omp simd
    for (int c = 0; c < C; ++c) {
      fax[c] = static_cast<float>(ax[c]), fay[c] = static_cast<float>(ay[c]), faz[c] = static_cast<float>(az[c]);
      fbx[c] = static_cast<float>(bx[c]), fby[c] = static_cast<float>(by[c]), fbz[c] = static_cast<float>(bz[c]);
      const float rad = fr[c] + kScreenMargin;
      lox[c] = std::min(fax[c], fbx[c]) - rad, loy[c] = std::min(fay[c], fby[c]) - rad;
      loz[c] = std::min(faz[c], fbz[c]) - rad;
      hix[c] = std::max(fax[c], fbx[c]) + rad, hiy[c] = std::max(fay[c], fby[c]) + rad;
      hiz[c] = std::max(faz[c], fbz[c]) + rad;
    }
    float lx = 1e30f, ly = 1e30f, lz = 1e30f, hx = -1e30f, hy = -1e30f, hz = -1e30f;
#pragma omp simd reduction(min : lx, ly, lz) reduction(max : hx, hy, hz)
    for (int c = 0; c < C; ++c) {
      lx = std::min(lx, lox[c]), ly = std::min(ly, loy[c]), lz = std::min(lz, loz[c]);
      hx = std::max(hx, hix[c]), hy = std::max(hy, hiy[c]), hz = std::max(hz, hiz[c]);
    }
    arm_lo_[arm] = Vec3(lx, ly, lz);
    arm_hi_[arm] = Vec3(hx, hy, hz);
  }

  double ground_gap(size_t k) const {
    return std::min(caps_.az[k], caps_.bz[k]) - caps_.r[k] - caps_.ground_height;
  }

  bool ground_hit(int arm) const {
    const int C = caps_.per_arm;
    for (int g : caps_.ground_capsules) {
      if (ground_gap(static_cast<size_t>(arm) * C + g) < 0) return true;
    }
    return false;
  }

  // Whether the box of capsule c of arm `arm` meets the box [lo, hi].
  bool box_overlap(int arm, int c, const Vec3& lo, const Vec3& hi) const {
    const size_t f = static_cast<size_t>(arm) * stride_ + c;
    return flox_[f] <= hi.x() && fhix_[f] >= lo.x() && floy_[f] <= hi.y() && fhiy_[f] >= lo.y() &&
           floz_[f] <= hi.z() && fhiz_[f] >= lo.z();
  }

  // Whether the box of capsule c of arm p meets the box of any capsule of arm q: a cheap
  // vector test (compares only) that spares most kernel calls between neighbouring arms.
  bool box_meets_arm(int p, int c, int q, const int* mask) const {
    const size_t f = static_cast<size_t>(p) * stride_ + c;
    const float lx = flox_[f], ly = floy_[f], lz = floz_[f], hx = fhix_[f], hy = fhiy_[f], hz = fhiz_[f];
    for (int block = 0; block < stride_; block += kLanes) {
      const size_t o = static_cast<size_t>(q) * stride_ + block;
      const float *qlx = flox_.data() + o, *qly = floy_.data() + o, *qlz = floz_.data() + o;
      const float *qhx = fhix_.data() + o, *qhy = fhiy_.data() + o, *qhz = fhiz_.data() + o;
#ifdef __AVX512F__
      // Compare masks combined and tested at once (an OR reduction over the lanes would need a
      // horizontal shuffle sequence).
      __mmask16 m = _mm512_cmpneq_epi32_mask(_mm512_loadu_si512(mask + block), _mm512_setzero_si512());
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(lx), _mm512_loadu_ps(qhx), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hx), _mm512_loadu_ps(qlx), _CMP_GE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(ly), _mm512_loadu_ps(qhy), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hy), _mm512_loadu_ps(qly), _CMP_GE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(lz), _mm512_loadu_ps(qhz), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hz), _mm512_loadu_ps(qlz), _CMP_GE_OQ);
      if (m) return true;
#else
      int any = 0;
#pragma omp simd reduction(| : any)
      for (int k = 0; k < kLanes; ++k) {
        any |= (lx <= qhx[k]) & (hx >= qlx[k]) & (ly <= qhy[k]) & (hy >= qly[k]) & (lz <= qhz[k]) &
               (hz >= qlz[k]) & (mask[block + k] != 0);
      }
      if (any) return true;
#endif
    }
    return false;
  }

  // Whether capsule rows[0] or rows[1] of arm p may touch a lane of arm q selected by its mask
  // (float, with the screening margin). Two capsules per call give the CPU two independent
  // dependency chains to overlap: one capsule alone is latency-bound.
  bool capsules_near_arm(int p, const int* rows, const int* const* masks, int q) const {
    const size_t f0 = static_cast<size_t>(p) * stride_ + rows[0], f1 = static_cast<size_t>(p) * stride_ + rows[1];
    const float ax0 = fax_[f0], ay0 = fay_[f0], az0 = faz_[f0], bx0 = fbx_[f0], by0 = fby_[f0], bz0 = fbz_[f0];
    const float ax1 = fax_[f1], ay1 = fay_[f1], az1 = faz_[f1], bx1 = fbx_[f1], by1 = fby_[f1], bz1 = fbz_[f1];
    const float r0 = fr_[f0] + kScreenMargin, r1 = fr_[f1] + kScreenMargin, i0 = finv_[f0], i1 = finv_[f1];
    int any = 0;
    // Blocks of exactly kLanes lanes: a fixed trip count compiles to straight vector code.
    for (int block = 0; block < stride_; block += kLanes) {
      const size_t o = static_cast<size_t>(q) * stride_ + block;
      const float *ax = fax_.data() + o, *ay = fay_.data() + o, *az = faz_.data() + o;
      const float *bx = fbx_.data() + o, *by = fby_.data() + o, *bz = fbz_.data() + o;
      const float *r = fr_.data() + o, *inv = finv_.data() + o;
      const int *m0 = masks[0] + block, *m1 = masks[1] + block;
#pragma omp simd reduction(| : any)
      for (int k = 0; k < kLanes; ++k) {
        const float d0 = segment_distance_squared_inv(ax0, ay0, az0, bx0, by0, bz0, i0, ax[k], ay[k], az[k], bx[k],
                                                      by[k], bz[k], inv[k]);
        const float d1 = segment_distance_squared_inv(ax1, ay1, az1, bx1, by1, bz1, i1, ax[k], ay[k], az[k], bx[k],
                                                      by[k], bz[k], inv[k]);
        const float rr0 = r0 + r[k], rr1 = r1 + r[k];
        any |= ((d0 < rr0 * rr0) & (m0[k] != 0)) | ((d1 < rr1 * rr1) & (m1[k] != 0));
      }
    }
    return any != 0;
  }

  // Exact test of capsule c of arm p against the lanes of arm q selected by `mask`.
  bool capsule_hits_arm(int p, int c, int q, const int* mask) const {
    const int C = caps_.per_arm;
    for (int k = 0; k < C; ++k) {
      if (mask[k] && exact_pair_collides(p * C + c, q * C + k)) return true;
    }
    return false;
  }

  // Tests capsule groups of kRows at a time: `rows` holds `count` capsules of arm p (the
  // group is padded by repeating its last entry), each with its lane mask over arm q.
  bool group_hits(int p, int q, int* rows, const int** masks, int count) const {
    for (int u = count; u < kRows; ++u) {
      rows[u] = rows[count - 1];
      masks[u] = masks[count - 1];
    }
    if (!capsules_near_arm(p, rows, masks, q)) return false;
    for (int u = 0; u < count; ++u) {
      if (capsule_hits_arm(p, rows[u], q, masks[u])) return true;
    }
    return false;
  }

  // Whether any capsule of arm p collides with arm q. row_mask(c) gives capsule c's lane mask
  // over q's capsules, or null to skip the row; the rows kept go to the kernel kRows at a time.
  template <typename RowMask>
  bool rows_hit(int p, int q, RowMask row_mask) const {
    const int C = caps_.per_arm;
    int rows[kRows];
    const int* masks[kRows];
    int count = 0;
    for (int c = 0; c < C; ++c) {
      if (const int* mask = row_mask(c)) {
        rows[count] = c;
        masks[count] = mask;
        ++count;
      }
      if (count > 0 && (count == kRows || c == C - 1)) {
        if (group_hits(p, q, rows, masks, count)) return true;
        count = 0;
      }
    }
    return false;
  }

  // Rows whose capsule box meets no checked capsule's box are skipped: in free configurations
  // most non-adjacent links are apart, so few rows reach the kernel.
  bool self_hit(int arm) const {
    return rows_hit(arm, arm, [&](int c) -> const int* {
      const int* mask = self_mask_.data() + static_cast<size_t>(c) * stride_;
      return box_meets_arm(arm, c, arm, mask) ? mask : nullptr;
    });
  }

  // Arms p and q: disjoint arm boxes never touch; otherwise the capsules of p whose boxes meet
  // q's box and one of its capsules' boxes are tested against all of q's capsules.
  bool arms_hit(int p, int q) const {
    const Vec3 &plo = arm_lo_[p], &phi = arm_hi_[p], &qlo = arm_lo_[q], &qhi = arm_hi_[q];
    if ((plo.array() > qhi.array()).any() || (qlo.array() > phi.array()).any()) return false;
    const int* all = all_lanes_.data();
    return rows_hit(p, q, [&](int c) -> const int* {
      return box_overlap(p, c, qlo, qhi) && box_meets_arm(p, c, q, all) ? all : nullptr;
    });
  }

  // Exact (double) contact test of capsules i and j.
  bool exact_pair_collides(int i, int j) const {
    const double d2 = segment_distance_squared(caps_.ax[i], caps_.ay[i], caps_.az[i], caps_.bx[i], caps_.by[i],
                                               caps_.bz[i], caps_.ax[j], caps_.ay[j], caps_.az[j], caps_.bx[j],
                                               caps_.by[j], caps_.bz[j]);
    const double rr = caps_.r[i] + caps_.r[j];
    return d2 < rr * rr;
  }

  double pairs_min_distance(const int* I, const int* J, int m) const {
    const double *ax = caps_.ax.data(), *ay = caps_.ay.data(), *az = caps_.az.data();
    const double *bx = caps_.bx.data(), *by = caps_.by.data(), *bz = caps_.bz.data(), *r = caps_.r.data();
    double best = std::numeric_limits<double>::infinity();
#pragma omp simd reduction(min : best)
    for (int k = 0; k < m; ++k) {
      const int i = I[k], j = J[k];
      const double d2 = segment_distance_squared(ax[i], ay[i], az[i], bx[i], by[i], bz[i], ax[j], ay[j], az[j],
                                                 bx[j], by[j], bz[j]);
      best = std::min(best, std::sqrt(d2) - r[i] - r[j]);
    }
    return best;
  }

  TeamCapsules caps_;
  ArmData scratch_;
  std::vector<float> fax_, fay_, faz_, fbx_, fby_, fbz_, fr_, finv_;
  std::vector<float> flox_, floy_, floz_, fhix_, fhiy_, fhiz_;
  std::vector<Vec3> arm_lo_, arm_hi_;
  std::vector<std::vector<int>> earlier_arms_;  // earlier_arms_[q]: arms p < q that may touch q
  std::vector<int> self_i_, self_j_, cross_i_, cross_j_;
  std::vector<int> self_mask_, all_lanes_;
  int stride_ = 0;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_native_checker(const Team& team) {
  return std::make_unique<NativeChecker>(team);
}

}  // namespace armada::detail
