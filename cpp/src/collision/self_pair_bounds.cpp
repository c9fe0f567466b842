#include "collision/self_pair_bounds.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>

#include "collision/convex_distance.hpp"

namespace armada::detail {
namespace {

constexpr double kTwoPi = 6.283185307179586;
// Subtracted from every bound: the GJK distances of the tables converge to 1e-9 m.
constexpr double kGuard = 1e-7;

// The largest distance of the vertices of polytope B (posed by T) from the point o, and from
// the line through o along the unit direction u.
double farthest_from_point(const ConvexSpec& B, const Transform& T, const Vec3& o) {
  double r = 0;
  for (const Vec3& v : B.vertices) r = std::max(r, (T.apply(v) - o).norm());
  return r;
}
double farthest_from_line(const ConvexSpec& B, const Transform& T, const Vec3& o, const Vec3& u) {
  double r = 0;
  for (const Vec3& v : B.vertices) {
    const Vec3 d = T.apply(v) - o;
    r = std::max(r, (d - d.dot(u) * u).norm());
  }
  return r;
}

}  // namespace

double SelfPairBounds::Table::lower_bound(const double* q) const {
  size_t index = 0;
  double moved = 0;
  for (int k = 0; k < 2 && joint[k] >= 0; ++k) {
    const double x = q[joint[k]];
    const double u = x / step[k];
    // NaN, infinite or absurd angles get no bound (the exact test decides).
    if (!(std::abs(u) < 0x1p52)) return -std::numeric_limits<double>::infinity();
    const double g = std::nearbyint(u);
    moved += rate[k] * std::abs(u - g) * step[k];
    // cells is a power of two: the low bits of the two's complement index wrap it into a turn.
    const auto i = static_cast<size_t>(static_cast<long long>(g)) & static_cast<size_t>(cells[k] - 1);
    index = index * static_cast<size_t>(cells[k]) + i;
  }
  return static_cast<double>(separation[index]) - moved - kGuard;
}

SelfPairBounds::SelfPairBounds(const ArmModel& model, int cells) {
  if (cells < 2 || (cells & (cells - 1)) != 0) {
    throw std::invalid_argument("SelfPairBounds: expected a power of two of at least 2 grid points per joint, got " +
                                std::to_string(cells));
  }
  const auto& frames = model.frames();
  frames_ = static_cast<int>(frames.size());
  index_.assign(static_cast<size_t>(frames_) * frames_, -1);
  ArmData data(model);
  for (auto [fa, fb] : model.self_collision_pairs()) {
    if (model.is_never_in_contact(fa, fb)) continue;
    // The joints between the links: fa must be an ancestor of fb.
    int lo = fa, hi = fb;
    auto joints_between = [&](int top, int bottom, std::vector<int>& moved_frames) {
      moved_frames.clear();
      for (int f = bottom; f >= 0; f = frames[f].parent) {
        if (f == top) {
          std::reverse(moved_frames.begin(), moved_frames.end());
          return true;
        }
        if (frames[f].joint >= 0) moved_frames.push_back(f);
      }
      return false;
    };
    std::vector<int> moved;
    if (!joints_between(lo, hi, moved)) {
      std::swap(lo, hi);
      if (!joints_between(lo, hi, moved)) continue;
    }
    if (moved.empty() || moved.size() > 2) continue;
    Table t;
    t.fa = std::min(fa, fb), t.fb = std::max(fa, fb);
    const ConvexSpec& A = model.convexes()[model.convex_of_frame(lo)];
    const ConvexSpec& B = model.convexes()[model.convex_of_frame(hi)];
    // Rates at the zero configuration: the last joint's from its axis, each earlier joint's from
    // its origin through the origins after it (distances every later joint leaves unchanged).
    forward_kinematics(model, Transform::identity(), JointVector::Zero(), data);
    const int last = static_cast<int>(moved.size()) - 1;
    const Transform& TB0 = data.frames[hi];
    for (int k = last; k >= 0; --k) {
      const Transform& F = data.frames[moved[k]];
      if (k == last) {
        t.rate[k] = farthest_from_line(B, TB0, F.t, F.R * frames[moved[k]].axis);
      } else {
        t.rate[k] = (data.frames[moved[k + 1]].t - F.t).norm() + farthest_from_point(B, TB0, data.frames[moved[k + 1]].t);
      }
      t.joint[k] = frames[moved[k]].joint;
      t.cells[k] = cells;
      t.step[k] = kTwoPi / cells;
    }
    double slack = 0;
    for (int k = 0; k <= last; ++k) slack += t.rate[k] * t.step[k] / 2;
    t.cap = static_cast<float>(slack + 1e-3);
    const double reach = A.margin + B.margin;
    const int n0 = t.cells[0], n1 = last == 1 ? t.cells[1] : 1;
    t.separation.resize(static_cast<size_t>(n0) * n1);
    JointVector q = JointVector::Zero();
    for (int i = 0; i < n0; ++i) {
      q[t.joint[0]] = i * t.step[0];
      for (int j = 0; j < n1; ++j) {
        if (last == 1) q[t.joint[1]] = j * t.step[1];
        forward_kinematics(model, Transform::identity(), q, data, std::max(lo, hi) + 1);
        const double d = convex_distance(A, data.frames[lo], B, data.frames[hi], reach + t.cap, reach);
        const double s = std::clamp(d - reach, 0.0, static_cast<double>(t.cap));
        float f = static_cast<float>(s);
        if (static_cast<double>(f) > s) f = std::nextafter(f, 0.0f);
        t.separation[static_cast<size_t>(i) * n1 + j] = f;
      }
    }
    index_[static_cast<size_t>(t.fa) * frames_ + t.fb] = static_cast<int>(tables_.size());
    tables_.push_back(std::move(t));
  }
}

std::shared_ptr<const SelfPairBounds> SelfPairBounds::of(const ArmModel& model) {
  static std::mutex mutex;
  static std::map<std::uint64_t, std::shared_ptr<const SelfPairBounds>> cache;
  const std::uint64_t key = model.geometry_hash();
  const std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[key];
  if (!slot) slot = std::make_shared<const SelfPairBounds>(model, kCells);
  return slot;
}

}  // namespace armada::detail
