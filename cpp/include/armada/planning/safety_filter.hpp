// A decentralized safety filter on the actions of any planner: each arm, from its own
// observation alone (its neighbours' joints and base poses are in its sequence), scales its
// action down to the largest of a few factors whose commanded configuration keeps it clear of its
// neighbours at their current configurations (and, with a lead, where their last step takes them
// next), and of itself and the ground.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "armada/collision/team.hpp"
#include "armada/robot/arm_model.hpp"

namespace armada {

class CollisionChecker;

/// Options of the safety filter.
struct SafetyFilterOptions {
  /// Separation (m) the commanded configuration must keep from every neighbour (at its current
  /// configuration). Self and ground contacts keep the backend's geometry. 0: contact only.
  double clearance = 0.01;
  /// Factors tried in order (each in (0, 1], decreasing); the action is multiplied by the first
  /// one that passes, and by 0 when none does. A scale that fails the clearance can still pass on
  /// contact alone: where no factor keeps the clearance (the arm is already within it), the
  /// first factor free of contact is taken.
  std::vector<double> scales{1.0, 0.5, 0.25};
  /// Collision backend of the checks (collision/collision_checker.hpp).
  std::string backend = "native";
  /// Fraction of the (scaled) action whose configuration is checked, in (0, 1]: 1 checks the
  /// commanded joint target q + s * action; the env's step reaches about 0.215 of it (12 substeps
  /// at Kp 0.02: 1 - 0.98^12), so smaller values check where the arm will be after the step, and
  /// larger ones look that many steps further along the action.
  double reach = 1.0;
  /// Steps of each neighbour's latest motion to extrapolate, >= 0: with lead L > 0 the commanded
  /// configuration must also pass against the neighbours at q(t) + L (q(t) - q(t-1)), where they
  /// are headed, not only where they are (both arms of a pair check against the other's current
  /// joints, so both can step into the same gap). Where no factor passes against both, the checks
  /// fall back to the current joints alone, as with lead 0 (the default, no extrapolation).
  double lead = 0.0;
  /// Spacing (rad) of the checks along the way, >= 0: with r > 0 the configurations between the
  /// arm's joints and the checked one are checked too, at most r apart in every joint (the env's
  /// step moves an arm along that straight joint-space segment, so an action whose end is clear
  /// can still pass through a neighbour); 0 (the default) checks the end only.
  double resolution = 0.0;
  /// Yielding (rad, >= 0; 0, the default: off). With y > 0 an arm makes way for a stuck
  /// neighbour: one whose joints did not move since t-1 (by more than yield_stopped in any joint),
  /// whose end effector is at least yield_tolerance from its target and farther from it than the
  /// arm's own, within yield_distance of the arm. Its action is then replaced by a step of y (in
  /// its largest joint) up the gradient of the two arms' separation with respect to its own
  /// joints, away from the nearest such neighbour; that step is filtered like any action. (The
  /// separation is the two arms' from each other, CollisionChecker::arm_distance: neither arm's
  /// self pairs nor the ground.) A team whose arms all wait on each other otherwise stays stuck until the episode ends. Every
  /// arm decides from its own observation alone, and of two arms only the one nearer its target
  /// yields, so the rule needs no communication.
  double yield_step = 0.0;
  /// Separation (m) from a stuck neighbour within which an arm yields to it (> 0).
  double yield_distance = 0.05;
  /// Distance (m) of a neighbour's end effector from its target at which it counts as not
  /// arrived, and so may be yielded to (> 0).
  double yield_tolerance = 0.02;
  /// Largest joint motion (rad) since t-1 of a neighbour that counts as stopped (> 0; infinity:
  /// every neighbour short of its target may be yielded to, moving or not).
  double yield_stopped = 1e-3;
  /// Progress (m, >= 0; 0, the default: off) below which a moving neighbour counts as stuck too:
  /// with p > 0 a neighbour whose end effector came less than p closer to its target since t-1
  /// may be yielded to as a stopped one may (an arm that slides or wanders round a blocked spot
  /// moves without arriving).
  double yield_progress = 0.0;
  /// Sliding (>= 0; 0, the default: off). With s > 0 an arm whose own action every factor stops
  /// tries once more: the action with its part toward the obstacle removed and a push away of s
  /// times its largest joint step, both along the gradient of the separation from it in the arm's
  /// own joints. The obstacle is the arm itself and the ground where the action's way at the
  /// smallest factor meets them (the gradient of the arm's own separation at the first such
  /// sample), else its nearest neighbour within yield_distance (CollisionChecker::arm_distance).
  /// That action is filtered like any; where it passes, the arm goes round the obstacle instead
  /// of holding still. (A yielding step is not slid.)
  double slide = 0.0;

  /// Throws std::invalid_argument naming the first option out of range.
  void validate() const;
};

/// The filter, with the checkers of the teams it has seen: an arm's team (its neighbours' base
/// poses in its frame) is fixed through an episode, so its checkers are built once (building a
/// clearance checker costs far more than a query). Not thread-safe: one per thread.
class SafetyFilter {
 public:
  /// A filter for arms of `model` (not owned; must outlive the filter). Throws
  /// std::invalid_argument for bad options or an unknown backend.
  SafetyFilter(const ArmModel& model, const SafetyFilterOptions& options);
  ~SafetyFilter();
  SafetyFilter(SafetyFilter&&) noexcept;
  SafetyFilter& operator=(SafetyFilter&&) noexcept;

  /// Filters `count` arms' actions (count x 6, row-major, rad) in place from their observations,
  /// laid out as the env writes them (arm a's sequence at observations[a * seq_capacity * 107],
  /// its own element last, lengths[a] elements; see env/observation.hpp). Each arm's checks see
  /// only its own sequence: the team of its neighbours at their base poses and joints at t, in
  /// its own base frame. Arms with length 0 are left as they are. `applied` (count, may be null)
  /// receives each arm's factor (1 for an untouched action). Throws std::invalid_argument for a
  /// base pose that is not a pose or a joint position that is not finite (nothing is written then).
  void filter(const float* observations, const std::int32_t* lengths, int count, int seq_capacity, double* actions,
              double* applied = nullptr);

  /// The options.
  const SafetyFilterOptions& options() const { return options_; }
  /// Arm actions replaced by a yielding step since creation.
  long long yields() const { return yields_; }
  /// Arm actions stopped by every factor and replaced by a sliding action that passed, since
  /// creation.
  long long slides() const { return slides_; }
  /// Teams whose checkers are held: at most cache_capacity(), or one call's arms where those are
  /// more (the cache is emptied before a call that could take it past that).
  int cached_teams() const;
  /// Most teams held.
  static constexpr int cache_capacity() { return 1024; }

 private:
  struct Checkers;
  struct Cache;
  Checkers& checkers_for(const float* sequence, int length);
  CollisionChecker& pair_checker(const float* sequence, int neighbour, int self);
  bool yielding_action(const float* sequence, int length, const TeamConfiguration& Q, double* action);
  bool sliding_action(const float* sequence, int length, const TeamConfiguration& Q, double scale, double* action);
  CollisionChecker* nearest_neighbour(const float* sequence, int length, const TeamConfiguration& Q, bool stuck_only,
                                      TeamConfiguration& pair, double& distance);
  const ArmModel* model_;
  SafetyFilterOptions options_;
  std::unique_ptr<Cache> cache_;
  long long yields_ = 0;
  long long slides_ = 0;
};

}  // namespace armada
