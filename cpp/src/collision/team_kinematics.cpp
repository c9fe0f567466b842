#include "collision/team_kinematics.hpp"

#include <algorithm>

#include "collision/backends.hpp"
#include "robot/fast_sincos.hpp"

namespace armada::detail {

namespace {

constexpr int W = TeamKinematics::kLanes;

// out = r0 * x + r1 * y + r2 * z + t over the lanes: a 3-vector through one row of a transform.
inline void row_apply(const double* __restrict r0, const double* __restrict r1, const double* __restrict r2,
                      const double* __restrict t, double x, double y, double z, double* __restrict out) {
#pragma omp simd
  for (int k = 0; k < W; ++k) out[k] = r0[k] * x + r1[k] * y + r2[k] * z + t[k];
}

}  // namespace

TeamKinematics::TeamKinematics(const Team& team) : model_(&team.model()), arms_(team.size()) {
  const ArmModel& m = *model_;
  frame_count_ = m.collision_frame_count();
  capsule_count_ = static_cast<int>(m.capsules().size());
  blocks_ = (arms_ + W - 1) / W;
  bases_.assign(static_cast<size_t>(blocks_) * kRowsPerFrame * W, 0.0);
  for (int arm = 0; arm < arms_; ++arm) base_transforms_.push_back(team.base(arm));
  // Frame 0 is each arm's base, fixed for the team; padding lanes get the identity.
  for (int block = 0; block < blocks_; ++block) {
    double* base = bases_.data() + static_cast<size_t>(block) * kRowsPerFrame * W;
    for (int k = 0; k < W; ++k) {
      const int arm = block * W + k;
      const Transform T = arm < arms_ ? base_transforms_[arm] : Transform::identity();
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) base[(3 * i + j) * W + k] = T.R(i, j);
        base[(9 + i) * W + k] = T.t[i];
      }
    }
  }
}

void TeamKinematics::compute(const TeamConfiguration& Q, double* capsules) const {
  check_team_configuration(arms_, Q);
  for (int block = 0; block < blocks_; ++block) compute_block(block, Q, capsules + block * block_capsule_doubles());
}

void TeamKinematics::compute_block(int block, const TeamConfiguration& Q, double* block_out, ArmData* frames,
                                   double* frame_rows) const {
  const int first = block * W, count = std::min(W, arms_ - first);
  if (count == 1) {
    // A lone arm (a one-arm team, or the last of 9 or 17): forward_kinematics does one arm in
    // less time than the vector code does a block. Padding lanes keep whatever they held.
    thread_local ArmData data(*model_);
    if (data.frames.size() < model_->frames().size()) data.frames.resize(model_->frames().size());
    forward_kinematics(*model_, base_transforms_[first], Q.row(first).transpose(), data, frame_count_);
    const auto& caps = model_->capsules();
    for (int ci = 0; ci < capsule_count_; ++ci) {
      const Transform& T = data.frames[caps[ci].frame];
      const Vec3 a = T.apply(caps[ci].a), b = T.apply(caps[ci].b);
      double* out = block_out + ci * kCapsuleCoordinates * W;
      for (int i = 0; i < 3; ++i) out[i * W] = a[i], out[(3 + i) * W] = b[i];
    }
    if (frames) std::copy(data.frames.begin(), data.frames.begin() + frame_count_, frames[0].frames.begin());
    return;
  }
  // The moving frames, per thread: every instance computes into the same memory.
  thread_local std::vector<double, Eigen::aligned_allocator<double>> scratch;
  const size_t frame_doubles = static_cast<size_t>(kRowsPerFrame) * W;
  if (scratch.size() < frame_count_ * frame_doubles) scratch.resize(frame_count_ * frame_doubles);
  const double* base = bases_.data() + block * frame_doubles;
  double* rows = frame_rows ? frame_rows : scratch.data();
  if (frame_rows) std::copy(base, base + frame_doubles, frame_rows);
  auto frame = [&](int f) -> double* { return f == 0 ? const_cast<double*>(base) : rows + f * frame_doubles; };

  alignas(64) double angles[kDof * W] = {}, sines[kDof * W], cosines[kDof * W], PRbuf[9 * W];
  for (int k = 0; k < count; ++k) {
    for (int j = 0; j < kDof; ++j) angles[j * W + k] = Q(first + k, j);
  }
  sincos_array(angles, sines, cosines, kDof * W);

  const auto& specs = model_->frames();
  for (int f = 1; f < frame_count_; ++f) {
    const FrameSpec& spec = specs[f];
    const double* __restrict P = frame(spec.parent);
    double* __restrict out = frame(f);
    // Origin: t = R_parent * t_origin + t_parent.
    const Vec3& to = spec.origin.t;
    for (int i = 0; i < 3; ++i) {
      row_apply(P + (3 * i) * W, P + (3 * i + 1) * W, P + (3 * i + 2) * W, P + (9 + i) * W, to.x(), to.y(), to.z(),
                out + (9 + i) * W);
    }
    // PR = R_parent * R_origin (the parent's rows themselves when R_origin is the identity).
    const double* PR = P;
    if (!spec.origin_rotation_identity) {
      const Mat3& Ro = spec.origin.R;
      for (int i = 0; i < 3; ++i) {
        const double *r0 = P + (3 * i) * W, *r1 = r0 + W, *r2 = r1 + W;
        for (int j = 0; j < 3; ++j) {
          const double o0 = Ro(0, j), o1 = Ro(1, j), o2 = Ro(2, j);
          double* __restrict e = PRbuf + (3 * i + j) * W;
#pragma omp simd
          for (int k = 0; k < W; ++k) e[k] = r0[k] * o0 + r1[k] * o1 + r2[k] * o2;
        }
      }
      PR = PRbuf;
    }
    if (spec.joint < 0) {
      std::copy(PR, PR + 9 * W, out);
      continue;
    }
    const double* __restrict s = sines + spec.joint * W;
    const double* __restrict c = cosines + spec.joint * W;
    if (spec.unit_axis >= 0) {
      // Rotation about a unit axis: column ax is kept, columns u and v turn by the angle.
      const int ax = spec.unit_axis, u = (ax + 1) % 3, v = (ax + 2) % 3;
      for (int i = 0; i < 3; ++i) {
        const double *pa = PR + (3 * i + ax) * W, *pu = PR + (3 * i + u) * W, *pv = PR + (3 * i + v) * W;
        double *__restrict oa = out + (3 * i + ax) * W, *__restrict ou = out + (3 * i + u) * W,
                           *__restrict ov = out + (3 * i + v) * W;
#pragma omp simd
        for (int k = 0; k < W; ++k) {
          oa[k] = pa[k];
          ou[k] = c[k] * pu[k] + s[k] * pv[k];
          ov[k] = c[k] * pv[k] - s[k] * pu[k];
        }
      }
    } else {
      // General axis a: R = PR * (c I + s [a]x + (1 - c) a a^T) (Rodrigues).
      const Vec3& a = spec.axis;
      const double cross[3][3] = {{0, -a.z(), a.y()}, {a.z(), 0, -a.x()}, {-a.y(), a.x(), 0}};
      for (int i = 0; i < 3; ++i) {
        const double *p0 = PR + (3 * i) * W, *p1 = p0 + W, *p2 = p1 + W;
        for (int j = 0; j < 3; ++j) {
          double* __restrict e = out + (3 * i + j) * W;
#pragma omp simd
          for (int k = 0; k < W; ++k) {
            const double one_c = 1.0 - c[k];
            const double m0 = (j == 0 ? c[k] : 0.0) + s[k] * cross[0][j] + one_c * a[0] * a[j];
            const double m1 = (j == 1 ? c[k] : 0.0) + s[k] * cross[1][j] + one_c * a[1] * a[j];
            const double m2 = (j == 2 ? c[k] : 0.0) + s[k] * cross[2][j] + one_c * a[2] * a[j];
            e[k] = p0[k] * m0 + p1[k] * m1 + p2[k] * m2;
          }
        }
      }
    }
  }

  if (frames && !frame_rows) {
    for (int f = 0; f < frame_count_; ++f) {
      for (int k = 0; k < count; ++k) frames[k].frames[f] = f == 0 ? frame_of(base, 0, k) : frame_of(rows, f, k);
    }
  }
  // Capsule end points: R_frame * p + t_frame for both ends.
  const auto& caps = model_->capsules();
  for (int ci = 0; ci < capsule_count_; ++ci) {
    const CapsuleSpec& cap = caps[ci];
    const double* F = frame(cap.frame);
    for (int end = 0; end < 2; ++end) {
      const Vec3& p = end == 0 ? cap.a : cap.b;
      for (int i = 0; i < 3; ++i) {
        row_apply(F + (3 * i) * W, F + (3 * i + 1) * W, F + (3 * i + 2) * W, F + (9 + i) * W, p.x(), p.y(), p.z(),
                  block_out + (ci * kCapsuleCoordinates + 3 * end + i) * W);
      }
    }
  }
}

}  // namespace armada::detail
