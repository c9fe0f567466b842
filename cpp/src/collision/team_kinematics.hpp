// Forward kinematics of a whole team at once, vectorized across arms.
//
// Arms are taken in blocks of kLanes (eight doubles: one AVX-512 register). Within a block every
// quantity is a row of kLanes doubles, lane k belonging to arm 8 * block + k (lanes past the last
// arm are padding: an identity base at zero joint angles). Each step of the frame chain is then a
// loop of fixed length kLanes that compiles to single vector instructions, so one instruction
// advances eight arms where forward_kinematics advances one (and its 3x3 products leave most of
// a vector register empty). The arithmetic per arm is that of forward_kinematics.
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

  /// Kinematics of `team`'s arms through their first `frame_count` frames (0: all frames; never
  /// fewer than the frames that carry capsules).
  explicit TeamKinematics(const Team& team, int frame_count = 0);

  /// Computes the frames of every arm for configuration Q (one row per arm), then the world end
  /// points of every capsule of the model.
  void compute(const TeamConfiguration& Q);
  /// compute for the arms of one block only (arms kLanes * block onwards); Q must have the
  /// team's arm count (not checked here).
  void compute_block(int block, const TeamConfiguration& Q);
  /// Number of blocks of kLanes arms.
  int blocks() const { return blocks_; }

  /// Index of coordinate 0 (ax) of capsule c of arm `arm` in capsule_data(); coordinate k
  /// (ax, ay, az, bx, by, bz) lies k * kLanes doubles further.
  size_t capsule_index(int arm, int c) const {
    return ((static_cast<size_t>(arm / kLanes) * capsule_count_ + c) * kCapsuleCoordinates) * kLanes + arm % kLanes;
  }
  /// The capsule coordinates of every arm (see capsule_index), valid after compute.
  const double* capsule_data() const { return capsules_.data(); }
  /// Entry (i, j) of the world rotation of frame f of arm `arm`.
  double rotation(int arm, int f, int i, int j) const { return block_frame(arm / kLanes, f)[(3 * i + j) * kLanes + arm % kLanes]; }
  /// Entry i of the world origin of frame f of arm `arm`.
  double translation(int arm, int f, int i) const { return block_frame(arm / kLanes, f)[(9 + i) * kLanes + arm % kLanes]; }

 private:
  using Buffer = std::vector<double, Eigen::aligned_allocator<double>>;
  // Frame f of a block: 12 rows of kLanes (rotation row-major, then origin).
  static constexpr int kRowsPerFrame = 12;
  const double* block_frame(int block, int f) const {
    return frames_.data() + (static_cast<size_t>(block) * frame_count_ + f) * kRowsPerFrame * kLanes;
  }
  double* block_frame(int block, int f) {
    return frames_.data() + (static_cast<size_t>(block) * frame_count_ + f) * kRowsPerFrame * kLanes;
  }
  // End points of a block's capsules on the base frame (on_base) or on the moving frames.
  void capsule_rows(int block, bool on_base);

  const ArmModel* model_;
  int arms_ = 0, blocks_ = 0, frame_count_ = 0, capsule_count_ = 0;
  Buffer frames_, capsules_;
};

}  // namespace armada::detail
