// Joint-space lower bounds of the exact separation of self pairs that few joints move.
//
// Two links of one arm with k joints between them are posed relative to each other by those k
// angles alone. For k <= 2 the exact separation of their inflated polytopes is tabulated once
// per model on a periodic grid of those angles; a query then bounds its separation from below
// by the value at the nearest grid point minus how far the links can move between the two:
// rotating a joint by delta moves a point at distance r from its axis by at most r * |delta|,
// and the separation of two bodies changes by at most the largest displacement of either. A
// positive bound proves the pair apart without a GJK search.
//
// On the UR5 this settles base_link / upper_arm_link, whose capsules touch at home and which
// otherwise needs an exact test for every arm in nearly every query, and wrist_1 / wrist_3.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "armada/robot/arm_model.hpp"

namespace armada::detail {

/// The tables of one model (immutable once built; shared by every checker of that model).
class SelfPairBounds {
 public:
  /// The table of one link pair (frames fa < fb, fa an ancestor of fb).
  struct Table {
    int fa = -1, fb = -1;
    /// The joints between the two links (indices into the configuration), nearest fa first;
    /// joint[1] is -1 for a single joint.
    int joint[2] = {-1, -1};
    /// Grid points per joint over one turn.
    int cells[2] = {1, 1};
    /// Grid spacing per joint (2 pi / cells).
    double step[2] = {0, 0};
    /// Displacement bound of fb's inflated polytope relative to fa per radian of each joint (m).
    double rate[2] = {0, 0};
    /// Separation of the inflated polytopes at each grid point (joint 0's index major), rounded
    /// down, capped at `cap`; 0 where they touch.
    std::vector<float> separation;
    float cap = 0;

    /// A lower bound of the pair's separation at configuration q (finite angles).
    double lower_bound(const double* q) const;
  };

  /// The tables of `model`, built on first request and cached by the model's geometry (frames,
  /// joints, polytopes), so every checker of an equal model shares them. Thread safe.
  static std::shared_ptr<const SelfPairBounds> of(const ArmModel& model);

  /// Builds the tables of every self pair of `model` (self_collision_pairs, less
  /// never_in_contact) with at most two joints between its links, with `cells` grid points per
  /// joint.
  SelfPairBounds(const ArmModel& model, int cells);

  /// The table of frames fa and fb (either order), or nullptr when the pair has none.
  const Table* table(int fa, int fb) const {
    if (fa > fb) std::swap(fa, fb);
    const int k = index_[static_cast<size_t>(fa) * frames_ + fb];
    return k < 0 ? nullptr : &tables_[k];
  }
  /// Every table.
  const std::vector<Table>& tables() const { return tables_; }

  /// Grid points per joint of the cached tables.
  static constexpr int kCells = 256;

 private:
  int frames_ = 0;
  std::vector<int> index_;  // frames_ x frames_, -1 where no table
  std::vector<Table> tables_;
};

}  // namespace armada::detail
