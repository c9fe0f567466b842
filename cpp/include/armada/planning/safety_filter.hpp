// A decentralized safety filter on the actions of any planner: each arm, from its own
// observation alone (its neighbours' joints and base poses are in its sequence), scales its
// action down to the largest of a few factors whose commanded configuration keeps it clear of its
// neighbours at their current configurations (and, with a lead, where their last step takes them
// next), and of itself and the ground.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "armada/collision/team.hpp"
#include "armada/robot/arm_model.hpp"

namespace armada {

class CollisionChecker;
struct EnvModel;

/// Options of the safety filter. Each option's name and meaning are listed once, in
/// visit_fields() below: the bindings, records, command-line flags and docs are generated from it.
struct SafetyFilterOptions {
  double clearance = 0.01;
  std::vector<double> scales{1.0, 0.5, 0.25};
  std::string backend = "native";
  double reach = 1.0;
  double lead = 0.0;
  double resolution = 0.0;
  double yield_step = 0.0;
  double yield_distance = 0.05;
  double yield_tolerance = 0.02;
  double yield_stopped = 1e-3;
  double yield_progress = 0.0;
  double slide = 0.0;
  int substeps = 0;
  double kp = 0.02;
  double substep_dt = 1.0 / 240.0;
  double action_limit = 1.0;
  double motion_margin = 0.0;
  double substep_spacing = 0.0;

  /// Throws std::invalid_argument naming the first option out of range.
  void validate() const;

  /// Calls v(name, member pointer, description) for every option, in declaration order.
  template <typename Visitor>
  static void visit_fields(Visitor&& v);

  bool operator==(const SafetyFilterOptions& other) const;
  bool operator!=(const SafetyFilterOptions& other) const { return !(*this == other); }
};

template <typename Visitor>
void SafetyFilterOptions::visit_fields(Visitor&& v) {
  using O = SafetyFilterOptions;
  v("clearance", &O::clearance,
    "Separation (m) the commanded configuration must keep from every neighbour (at its current configuration), "
    ">= 0; self and ground contacts keep the backend's geometry. 0: contact only.");
  v("scales", &O::scales,
    "Factors tried in order, each in (0, 1] and decreasing: the action is multiplied by the first one that "
    "passes, by 0 when none does. The tests, in order: 0, the clearance on the whole way; 1 (with substeps), the "
    "clearance over the env step's substeps and no contact beyond; 2, no contact (where no factor keeps the "
    "clearance: the arm is within it already).");
  v("backend", &O::backend, "Collision backend of the checks (native, fcl or bullet).");
  v("reach", &O::reach,
    "Fraction of the scaled action whose configuration is checked, in (0, 1]: 1 checks the commanded joint "
    "target q + s * action; the env's step reaches about 0.215 of it (12 substeps at Kp 0.02).");
  v("lead", &O::lead,
    "Steps of each neighbour's latest motion to extrapolate, >= 0: with L > 0 the commanded configuration must "
    "also pass against the neighbours at q(t) + L (q(t) - q(t-1)), where they are headed, falling back to their "
    "current joints alone where no factor passes both. 0: their current joints only.");
  v("resolution", &O::resolution,
    "Spacing (rad) of the checks along the way, >= 0: with r > 0 the configurations between the arm's joints "
    "and the checked one are checked too, at most r apart in every joint. 0: the end only.");
  v("yield_step", &O::yield_step,
    "Yielding (rad, >= 0; 0: off): an arm within yield_distance of a stuck neighbour (stopped since t-1, at "
    "least yield_tolerance from its target and farther from it than the arm's own) replaces its action by a "
    "step this large (in its largest joint) up the gradient of their separation, filtered like any action. Of "
    "two arms only the one nearer its target yields, so the rule needs no communication.");
  v("yield_distance", &O::yield_distance,
    "Separation (m, > 0) from a stuck neighbour within which an arm yields to it, and within which sliding "
    "looks for the neighbour to slide off.");
  v("yield_tolerance", &O::yield_tolerance,
    "Distance (m, > 0) of a neighbour's end effector from its target at which it counts as not arrived, and "
    "so may be yielded to.");
  v("yield_stopped", &O::yield_stopped,
    "Largest joint motion (rad, > 0) since t-1 of a neighbour that counts as stopped (inf: every neighbour "
    "short of its target may be yielded to, moving or not).");
  v("yield_progress", &O::yield_progress,
    "Progress (m, >= 0; 0: off) below which a moving neighbour counts as stuck too: a neighbour whose end "
    "effector came less than this closer to its target since t-1 may be yielded to as a stopped one may.");
  v("slide", &O::slide,
    "Sliding (>= 0; 0: off): an arm whose own action every factor stops tries once more with the action's part "
    "toward the obstacle removed and a push away of this times its largest joint step, both along the gradient "
    "of the separation from it. The obstacle is the arm itself and the ground where the action's way meets "
    "them, else its nearest neighbour within yield_distance. (A yielding step is not slid.)");
  v("substeps", &O::substeps,
    "Substeps of the env's joint control at which the way is checked too (>= 0; 0: off): with n > 0, the n "
    "configurations the arm passes through in one step toward its commanded target (q <- q + kp (target - q) per "
    "substep, each joint's move within its velocity limit times substep_dt, then within its range: the env's "
    "joint_substep, after the step is clipped to action_limit), which are where the env judges collisions. The "
    "env's defaults: 12, 0.02, 1/240 s, 1 rad. Test 2 of scales then also keeps each neighbour the clearance "
    "over them, or one the arm is within the clearance of now, no nearer than it is now.");
  v("kp", &O::kp, "Gain of that joint control, in (0, 1] (the env's kp).");
  v("substep_dt", &O::substep_dt, "Duration (s, > 0) of one substep of that control (the env's substep_dt).");
  v("action_limit", &O::action_limit,
    "Largest joint step (rad, > 0) of a commanded action in that control: each joint's is clipped to it (the "
    "env's action_limit).");
  v("motion_margin", &O::motion_margin,
    "With substeps (>= 0; 0: off): at each substep the arm must keep from every neighbour (at its joints now) "
    "the clearance plus this times the farthest any point of the arm has moved since the step began (in the "
    "last test, from a neighbour it is within the clearance of now: no nearer than it is now). At 1, two arms "
    "outside each other's clearance that both move keep it between them: each leaves room for the other.");
  v("substep_spacing", &O::substep_spacing,
    "With substeps (rad, >= 0; 0: every substep): of the substep configurations, only those at least this far "
    "(in the largest joint) from the last one kept are checked, starting from the arm's joints now, and always "
    "the last one, where the env's step ends. The substeps of a step are much closer together than the way's "
    "resolution (each moves kp of what is left), so at the resolution most are left out.");
}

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
  int way_samples(const JointVector& q, const double* action, double scale);
  void step_motion(const JointVector& q, int substeps);
  int way_hits(CollisionChecker& checker, const TeamConfiguration& team, const JointVector& q, const double* action,
               double scale);
  int way_hits_twice(CollisionChecker& checker, const TeamConfiguration& now, const TeamConfiguration& ahead,
                     const JointVector& q, const double* action, double scale);
  bool* hits_buffer(size_t count);
  const ArmModel* model_;
  SafetyFilterOptions options_;
  std::unique_ptr<Cache> cache_;
  long long yields_ = 0;
  long long slides_ = 0;
  std::shared_ptr<const ArmModel> grown_model_;  // the clearance checkers' model, grown once
  std::unique_ptr<EnvModel> control_;  // the env's joint control of the substep checks (substeps > 0)
  std::unique_ptr<ArmData> start_frames_, moved_frames_;  // step_motion's kinematics
  std::vector<double> motion_;  // step_motion's result, per substep
  std::vector<double> way_;  // the samples of the last way checked (way_samples), 6 per sample
  JointVector way_q_ = JointVector::Zero(), way_action_ = JointVector::Zero();  // that way's start and action
  double way_scale_ = std::numeric_limits<double>::quiet_NaN();  // its factor (NaN: none yet)
  int way_total_ = 0;  // its sample count
  int way_substeps_ = 0;  // how many of them are substeps (the first ones)
  std::unique_ptr<bool[]> way_hits_;  // their verdicts
  size_t way_hits_capacity_ = 0;
};

}  // namespace armada
