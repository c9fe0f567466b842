// Forward kinematics of a whole team at once, vectorized across arms.
//
// Arms are taken in blocks of kLanes (eight doubles: one AVX-512 register). Within a block every
// quantity is a row of kLanes doubles, lane k belonging to arm 8 * block + k (lanes past the last
// arm are padding: an identity base at zero joint angles). Each step of the frame chain is then a
// loop of fixed length kLanes that compiles to single vector instructions, so one instruction
// advances eight arms where forward_kinematics advances one (and its 3x3 products leave most of
// a vector register empty). The arithmetic per arm is that of forward_kinematics. The frames
// are intermediate: only the capsules' world end points are kept, in a buffer the caller owns.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "armada/collision/team.hpp"

namespace armada::detail {

class TeamKinematics {
 public:
  /// Arms per block: eight doubles fill one AVX-512 register.
  static constexpr int kLanes = 8;
  /// Coordinates per capsule: [ax, ay, az, bx, by, bz].
  static constexpr int kCapsuleCoordinates = 6;

  /// Kinematics of `team`'s arms through the frames that carry capsules.
  explicit TeamKinematics(const Team& team);

  /// Number of blocks of kLanes arms.
  int blocks() const { return blocks_; }
  /// Doubles of capsule coordinates for the whole team (see capsule_index).
  size_t capsule_doubles() const { return static_cast<size_t>(blocks_) * block_capsule_doubles(); }
  /// Doubles of capsule coordinates per block.
  size_t block_capsule_doubles() const { return static_cast<size_t>(capsule_count_) * kCapsuleCoordinates * kLanes; }
  /// Index of coordinate 0 (ax) of capsule c of arm `arm` in the capsule coordinates; coordinate
  /// k (ax, ay, az, bx, by, bz) lies k * kLanes doubles further.
  size_t capsule_index(int arm, int c) const {
    return ((static_cast<size_t>(arm / kLanes) * capsule_count_ + c) * kCapsuleCoordinates) * kLanes + arm % kLanes;
  }

  /// The world end points of every capsule of every arm for configuration Q (one row per arm),
  /// written to `capsules` (capsule_doubles() doubles, 64-byte aligned; see capsule_index).
  /// Throws std::invalid_argument when Q's row count is not the team's arm count.
  void compute(const TeamConfiguration& Q, double* capsules) const;
  /// compute for the arms of one block only (arms kLanes * block onwards), written to `block_out`
  /// (block_capsule_doubles() doubles, 64-byte aligned); Q must have the team's arm count (not
  /// checked here).
  /// With `frames`, the world transform of every frame through the last that carries a capsule
  /// is also written to frames[k].frames for each arm 8 * block + k of the block.
  /// With `frame_rows` (frame_row_doubles() doubles, 64-byte aligned) and more than one arm in
  /// the block, the frames go there instead, in the kinematics' own layout (see frame_of), and
  /// `frames` is left alone: a caller that needs few arms' frames copies only those. A lone arm
  /// (forward_kinematics) still writes `frames`.
  void compute_block(int block, const TeamConfiguration& Q, double* block_out, ArmData* frames = nullptr,
                     double* frame_rows = nullptr) const;
  /// Doubles of one block's frames in the row layout of compute_block's frame_rows.
  size_t frame_row_doubles() const { return static_cast<size_t>(frame_count_) * kRowsPerFrame * kLanes; }
  /// Frame f of lane k from a block's frame_rows: the transform compute_block's `frames` would
  /// hold, bit for bit.
  static Transform frame_of(const double* frame_rows, int f, int k) {
    const double* F = frame_rows + static_cast<size_t>(f) * kRowsPerFrame * kLanes;
    Transform T;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T.R(i, j) = F[(3 * i + j) * kLanes + k];
      T.t[i] = F[(9 + i) * kLanes + k];
    }
    return T;
  }

 private:
  // Frame f of a block: 12 rows of kLanes (rotation row-major, then origin).
  static constexpr int kRowsPerFrame = 12;

  const ArmModel* model_;
  int arms_ = 0, blocks_ = 0, frame_count_ = 0, capsule_count_ = 0;
  // Frame 0 (each arm's base) of every block; the moving frames live in a per-thread scratch
  // buffer shared by every instance, so that many teams (one per env) stay in the L1 cache.
  std::vector<double, Eigen::aligned_allocator<double>> bases_;
  std::vector<Transform> base_transforms_;  // the same, per arm
};

}  // namespace armada::detail
