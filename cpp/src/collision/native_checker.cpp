// The native backend, in three stages:
//  1. Forward kinematics of all arms at once, vectorized across arms (TeamKinematics: eight
//     arms per AVX-512 instruction, double), then each capsule's box, the arms' boxes, the
//     ground test and the self-collision test, all across arms in the same layout. A self row
//     (a capsule and its partners) is screened against the box of all its partners for eight
//     arms in one chain of compares, then each pair against its own box, and only pairs whose
//     boxes meet for some arm get the exact double distance, eight arms at a time.
//  2. Arm pairs: the static base distance (Team), then the arms' boxes.
//  3. Arm pairs whose boxes meet: float copies of both arms' capsule boxes in an arm-major
//     layout, padded to full vectors (16 floats on AVX-512); the capsules of each arm whose
//     boxes meet the other arm's box (one vector op per arm), then for each such capsule the
//     other arm's capsules whose boxes meet its own (one vector op); only those candidate
//     pairs get the exact double test. Float copies are made only for arms that reach stage 3.
// Every exact capsule test, in every query, uses one distance formula on the same double
// coordinates, so in_collision, colliding_arms and min_distance agree to the bit.
// The capsules contain the model's convex polytopes, so they are a conservative broad phase:
// with exact confirmation (the default) every contact they find is confirmed or rejected by
// GJK on the polytopes of the two links (or the lowest vertex, for the ground), once per link
// pair and query, and the verdicts are those of the exact geometry. Without it (the
// "capsules" backend) the capsules are the collision model.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <array>
#include <memory>
#include <stdexcept>
#include <string>

#if defined(__AVX512F__) || defined(__AVX__)
#include <immintrin.h>
#endif

#include "collision/backends.hpp"
#include "collision/convex_distance.hpp"
#include "collision/self_pair_bounds.hpp"
#include "collision/team_kinematics.hpp"

namespace armada::detail {
namespace {

// Stage 3's float boxes are widened by this margin. Float rounding of coordinates within a
// kilometre of the origin is below 6e-5 m, so no box shrinks past the double box it copies and
// no colliding pair is screened out; the pairs the boxes pass are decided in double precision.
constexpr float kScreenMargin = 1e-4f;
// Each arm's capsule boxes are padded to a multiple of this many lanes (the AVX-512 float
// width) with empty boxes, so a box test never falls back to a scalar remainder loop.
constexpr int kLanes = 16;
// A bit per capsule of an arm.
using LaneMask = std::uint64_t;
constexpr int kMaxCapsules = 64;
inline int lowest_bit(LaneMask m) { return __builtin_ctzll(m); }
// Stage 1 works on blocks of this many arms (the kinematics' lanes).
constexpr int W = TeamKinematics::kLanes;
// Box rows per capsule in stage 1: lo x, y, z, hi x, y, z.
constexpr int kBoxRows = 6;
// Stage 1 boxes are widened by this much, so that rounding in their corners can never
// screen out a pair that the exact test finds in contact.
constexpr double kBoxSlack = 1e-9;

class NativeChecker final : public CollisionChecker {
 public:
  // With group > 0, arms interact only within consecutive groups of `group` arms: a team of
  // several copies of one team, one sample of an edge per copy (see motion_in_collision).
  // With confirm, capsule contacts are confirmed on the convex polytopes (the model must have
  // them); without, the capsules decide.
  // With split >= 0, arm pairs join an arm before `split` to one from `split` on only: copies
  // of a moving arm before it, the other arms from it on (see moving_arm_collisions).
  // With `own` (a model of the same frames, joints and capsule axes as the team's), each arm's
  // self and ground contacts are those of `own`, and only arm pairs those of the team's model:
  // over a team of clearance_model(own, c), the clearance checker's verdicts in one pass.
  NativeChecker(const Team& team, bool confirm, int group = 0, int split = -1, const ArmModel* own = nullptr)
      : CollisionChecker(team),
        caps_(team, confirm),
        kin_(team),
        confirm_(confirm),
        self_model_(own ? own : &team.model()) {
    const int n = team.size(), C = caps_.per_arm;
    for (const ArmModel* model : {&team.model(), self_model_}) {
      if (confirm && model->convexes().empty()) {
        throw std::invalid_argument("the native backend confirms capsule contacts on the model's convex polytopes, and model '" +
                                    model->name() + "' has none: use the 'capsules' backend");
      }
    }
    if (own) {
      if (own->capsules().size() != team.model().capsules().size() || own->frames().size() != team.model().frames().size()) {
        throw std::invalid_argument("a native checker's own model must have the team model's frames and capsules");
      }
      std::vector<Pose> poses;
      for (int arm = 0; arm < n; ++arm) poses.push_back(team.base_pose(arm));
      const TeamCapsules alone(Team(*own, poses), confirm);
      caps_.self_pairs = alone.self_pairs;
      caps_.ground_capsules = alone.ground_capsules;
      caps_.ground_height = alone.ground_height;
    }
    if (confirm && !caps_.self_pairs.empty()) bounds_ = SelfPairBounds::of(*self_model_);
    frame_count_ = static_cast<int>(team.model().frames().size());
    for (const CapsuleSpec& cap : team.model().capsules()) cap_frame_.push_back(cap.frame);
    arm_frames_.assign(n, ArmData(team.model()));
    arm_stamp_.assign(n, 0);
    const size_t F = static_cast<size_t>(frame_count_);
    self_stamp_.assign(n * F * F, 0);
    self_result_.assign(n * F * F, 0);
    ground_stamp_.assign(n * F, 0);
    ground_result_.assign(n * F, 0);
    cross_stamp_.assign(F * F, 0);
    cross_result_.assign(F * F, 0);
    const Vec3 none = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
    if (group > 0) {
      auto& pairs = caps_.arm_pairs;
      pairs.erase(std::remove_if(pairs.begin(), pairs.end(), [&](const auto& pq) { return pq.first / group != pq.second / group; }),
                  pairs.end());
    }
    if (split >= 0) {
      sweep_split_ = split;
      auto& pairs = caps_.arm_pairs;
      pairs.erase(std::remove_if(pairs.begin(), pairs.end(),
                                 [&](const auto& pq) { return (pq.first < split) == (pq.second < split); }),
                  pairs.end());
    }
    self_axis_.assign(n * F * F, none);
    if (C > kMaxCapsules) {
      throw std::invalid_argument("the native collision backend supports at most 64 capsules per arm, the model has " +
                                  std::to_string(C));
    }
    radius_.resize(C);
    self_radius_.resize(C);
    inv_len2_.resize(C);
    for (int c = 0; c < C; ++c) {
      const CapsuleSpec& cap = team.model().capsules()[c];
      radius_[c] = cap.radius;
      self_radius_[c] = self_model_->capsules()[c].radius;
      // A capsule's length is fixed: every distance test uses this reciprocal (the same
      // guard for points as segment_distance_squared), so every query agrees to the bit.
      inv_len2_[c] = 1.0 / std::max((cap.b - cap.a).squaredNorm(), 1e-12);
    }
    // Stage 3 float capsule boxes, stride_ lanes per arm; the padding lanes are empty boxes.
    stride_ = (C + kLanes - 1) / kLanes * kLanes;
    // Stage 1 buffers: capsule boxes of every block of arms, lanes that hold a real arm, and the
    // squared contact distance of each self pair.
    blocks_ = (n + W - 1) / W;
    if (confirm) frame_rows_.resize(static_cast<size_t>(blocks_) * kin_.frame_row_doubles());
    rows_stamp_.assign(blocks_, 0u);
    lane_valid_.assign(blocks_, 0u);
    for (int arm = 0; arm < n; ++arm) lane_valid_[arm / W] |= 1u << (arm % W);
    // Self pairs by their first capsule; a row whose partners are exactly the capsules from
    // some index on is screened against that suffix's box, computed once for all rows.
    for (size_t pair = 0; pair < caps_.self_pairs.size(); ++pair) {
      const auto [a, b] = caps_.self_pairs[pair];
      if (self_rows_.empty() || self_rows_.back().capsule != a) self_rows_.push_back({a, pair, 0, -1});
      ++self_rows_.back().count;
      self_rr2_.push_back((self_radius_[a] + self_radius_[b]) * (self_radius_[a] + self_radius_[b]));
    }
    suffix_from_ = C;
    for (SelfRow& row : self_rows_) {
      const int first = caps_.self_pairs[row.first_pair].second;
      bool suffix = first + static_cast<int>(row.count) == C;
      for (size_t u = 0; suffix && u < row.count; ++u) suffix = caps_.self_pairs[row.first_pair + u].second == first + static_cast<int>(u);
      if (suffix) {
        row.suffix = first;
        suffix_from_ = std::min(suffix_from_, first);
      }
    }
    loaded_.assign(n, 0);
    arm_lo_.assign(n, Vec3::Zero());
    arm_hi_.assign(n, Vec3::Zero());
  }

  const char* backend() const override { return confirm_ ? "native" : "capsules"; }

  // The edge's samples, several at a time for a small team: up to eight arms fit one block, so
  // a team of n <= 4 arms checks 8 / n samples per query of a checker over that many copies of
  // the team (arm pairs only within a copy). The verdict is that of checking the samples one by
  // one; a collision is found at the same sample or a few samples later in the order.
  bool motion_in_collision(const TeamConfiguration& Qa, const TeamConfiguration& Qb, double resolution,
                           bool check_start) override {
    const int n = team_.size(), copies = W / n;
    if (copies < 2) return CollisionChecker::motion_in_collision(Qa, Qb, resolution, check_start);
    const int steps = motion_samples(Qa, Qb, resolution, check_start, order_);
    make_batch(copies);
    const int count = static_cast<int>(order_.size());
    for (int first = 0; first < count; first += copies) {
      // A last, partial batch repeats its last sample.
      for (int c = 0; c < copies; ++c) {
        motion_sample(Qa, Qb, order_[std::min(first + c, count - 1)], steps, sample_q_);
        batch_q_.middleRows(static_cast<Eigen::Index>(c) * n, n) = sample_q_;
      }
      checks_ += std::min(copies, count - first);
      const long long exact_before = batch_->exact_queries();
      const long long gjk_before = batch_->gjk_queries();
      const bool hit = batch_->in_collision(batch_q_);
      exact_queries_ += batch_->exact_queries() - exact_before;
      gjk_queries_ += batch_->gjk_queries() - gjk_before;
      if (hit) return true;
    }
    return false;
  }

  // Several configurations of a small team per query of the checker over copies of the team,
  // as motion_in_collision does: the SIMD lanes of stage 1 hold 8 / n configurations, and
  // copy_verdicts gives each copy's own verdict, so each is in_collision's.
  void in_collision_batch(const double* Q, size_t count, bool* out) override {
    const int n = team_.size(), copies = W / n;
    if (copies < 2 || count < 2) return CollisionChecker::in_collision_batch(Q, count, out);
    batch_copies(Q, count, out, [](size_t, int) {});
  }

  // As in_collision_batch, with the poses of frame `frame` that in_collision_with_pose gives:
  // both take them from arm_frames after the query's kinematics (each SIMD lane computes its
  // arm alone, so a configuration's frames do not depend on the lane it is in).
  void in_collision_batch_with_pose(const double* Q, size_t count, int frame, bool* out,
                                    std::vector<Transform>& poses) override {
    check_pose_frame(team_.model(), frame);
    const int n = team_.size(), copies = W / n;
    if (copies < 2 || count < 2 || frame >= team_.model().collision_frame_count()) {
      return CollisionChecker::in_collision_batch_with_pose(Q, count, frame, out, poses);
    }
    poses.resize(count * static_cast<size_t>(n));
    batch_copies(Q, count, out, [&](size_t b, int c) {
      for (int arm = 0; arm < n; ++arm) poses[b * n + arm] = batch_->frame_pose(c * n + arm, frame);
    });
  }

  // The configurations of a batch (in_collision_batch's layout) W / n at a time through the
  // checker over copies of the team: after each query, out[b] is the verdict of every
  // configuration b it held, and take(b, c) runs for it (c: its copy in the query).
  template <typename Take>
  void batch_copies(const double* Q, size_t count, bool* out, Take&& take) {
    const int n = team_.size(), copies = W / n;
    make_batch(copies);
    const size_t stride = static_cast<size_t>(n) * kDof;
    for (size_t first = 0; first < count; first += copies) {
      // A last, partial batch repeats its last configuration.
      for (int c = 0; c < copies; ++c) {
        const double* q = Q + std::min(first + c, count - 1) * stride;
        batch_q_.middleRows(static_cast<Eigen::Index>(c) * n, n) = Eigen::Map<const TeamConfiguration>(q, n, kDof);
      }
      const size_t used = std::min<size_t>(copies, count - first);
      checks_ += static_cast<long long>(used);
      const long long exact_before = batch_->exact_queries();
      const long long gjk_before = batch_->gjk_queries();
      batch_->copy_verdicts(batch_q_, n, batch_flags_);
      for (size_t c = 0; c < used; ++c) {
        out[first + c] = batch_flags_[c] != 0;
        take(first + c, static_cast<int>(c));
      }
      // The exact-stage counters count the copy checker's queries (one per batch of
      // configurations that needed the stage), as in motion_in_collision.
      exact_queries_ += batch_->exact_queries() - exact_before;
      gjk_queries_ += batch_->gjk_queries() - gjk_before;
    }
  }

  int batch_width() const override { return std::max(1, W / team_.size()); }

  // The samples of the moving (last) arm, W per query of a checker over W copies of the moving
  // arm (the first block) and the other arms (arm pairs only between a copy and another arm):
  // the other arms' kinematics once per call, the copies' every query, and self and ground
  // tests for the copies alone. Each copy's flag is colliding_arms' for the moving arm at that
  // sample.
  void moving_arm_collisions(const TeamConfiguration& Q, const double* samples, size_t count, bool* out,
                             size_t range_end = 0) override {
    check_team_configuration(team_.size(), Q);
    if (count < 2) return CollisionChecker::moving_arm_collisions(Q, samples, count, out);
    sweep(sweep_, sweep_q_, {&Q}, samples, count, {out}, range_end);
  }
  // The same with the others in two placements: a checker over W copies and the others twice
  // (Qa's, then Qb's), one kinematics and one self and ground test of each sample for both.
  void moving_arm_collisions_twice(const TeamConfiguration& Qa, const TeamConfiguration& Qb, const double* samples,
                                   size_t count, bool* out_a, bool* out_b, size_t range_end = 0) override {
    check_team_configuration(team_.size(), Qa);
    check_team_configuration(team_.size(), Qb);
    if (count < 2 || team_.size() < 2) {
      return CollisionChecker::moving_arm_collisions_twice(Qa, Qb, samples, count, out_a, out_b, range_end);
    }
    sweep(sweep_twice_, sweep_twice_q_, {&Qa, &Qb}, samples, count, {out_a, out_b}, range_end);
  }

  // moving_arm_collisions against each placement Qs[g] of the other arms, with `checker` (made
  // here on first use: W copies of the moving arm, then the others once per placement) and its
  // configuration buffer Q. With range_end, a sample is not tested against the other arms of a
  // placement where an earlier sample of its range collides with them (its self and ground
  // verdicts are computed for every lane anyway).
  void sweep(std::unique_ptr<NativeChecker>& checker, TeamConfiguration& Q,
             std::initializer_list<const TeamConfiguration*> Qs, const double* samples, size_t count,
             std::initializer_list<bool*> outs, size_t range_end) {
    // Per placement and range, the first colliding sample found so far (count: none).
    std::array<std::array<size_t, 2>, 2> first_hit;
    for (auto& g : first_hit) g.fill(count);
    const int others = team_.size() - 1, groups = static_cast<int>(Qs.size());
    if (groups < 1 || groups > 2 || static_cast<int>(outs.size()) != groups) {
      throw std::logic_error("a sweep takes one or two placements");
    }
    if (!checker) {
      std::vector<Pose> poses(W, team_.base_pose(others));
      for (int g = 0; g < groups; ++g) {
        for (int arm = 0; arm < others; ++arm) poses.push_back(team_.base_pose(arm));
      }
      checker = std::make_unique<NativeChecker>(Team(team_.model(), poses), confirm_, 0, W, own_model());
      Q.resize(W + groups * others, kDof);
    }
    int g = 0;
    for (const TeamConfiguration* placement : Qs) Q.middleRows(W + others * g++, others) = placement->topRows(others);
    for (size_t first = 0; first < count; first += W) {
      // A last, partial query repeats its last sample in lanes it does not test.
      for (int c = 0; c < W; ++c) {
        const double* q = samples + std::min(first + c, count - 1) * kDof;
        for (int k = 0; k < kDof; ++k) Q(c, k) = q[k];
      }
      const int used = static_cast<int>(std::min<size_t>(W, count - first));
      checks_ += static_cast<long long>(used) * groups;
      const long long exact_before = checker->exact_queries();
      const long long gjk_before = checker->gjk_queries();
      checker->sweep_query(Q, first > 0, used, groups, sweep_flags_, first, range_end, first_hit);
      g = 0;
      for (bool* out : outs) {
        for (int c = 0; c < used; ++c) out[first + c] = sweep_flags_[g * W + c] != 0;
        ++g;
      }
      exact_queries_ += checker->exact_queries() - exact_before;
      gjk_queries_ += checker->gjk_queries() - gjk_before;
    }
  }

  // One query of a sweep's checker (W copies of the moving arm in block 0, then `groups`
  // placements of the other arms, split W): flags[g * W + c] for the first `used` copies
  // against placement g, each colliding_arms' flag for that copy with the others there. With
  // others_kept, the other arms are where this checker's last query had them, and that query was
  // the last of this thread (its scratch still holds their capsules and boxes): their blocks are
  // not computed again. The other arms' own self and ground contacts are not tested (no copy's
  // flag depends on them).
  // `first` is the first copy's sample index, and first_hit (per placement and range) is updated
  // as the sweep's comment says, with range_end 0 meaning no range but the first.
  void sweep_query(const TeamConfiguration& Q, bool others_kept, int used, int groups, std::vector<char>& flags,
                   size_t first, size_t range_end, std::array<std::array<size_t, 2>, 2>& first_hit) {
    ++checks_;
    const unsigned previous = stamp_;
    begin_query(Q);
    const bool keep = others_kept && stamp_ == previous + 1;  // not across a wrap of the stamps
    prepare_block(0, Q);
    for (int block = 1; block < blocks_; ++block) {
      if (!keep) {
        prepare_block(block, Q);
        continue;
      }
      // The block's frames (its rows, or a lone arm's ArmData) are this query's too.
      if (rows_stamp_[block] == previous) rows_stamp_[block] = stamp_;
      for (int arm = block * W; arm < std::min(team_.size(), (block + 1) * W); ++arm) {
        if (arm_stamp_[arm] == previous) arm_stamp_[arm] = stamp_;
      }
    }
    arm_flags_.assign(team_.size(), 0);
    const unsigned valid = lane_valid_[0];
    lane_valid_[0] = used >= W ? valid : (1u << used) - 1;
    block_self_or_ground_hit(0, arm_flags_.data());
    lane_valid_[0] = valid;
    flags.resize(static_cast<size_t>(groups) * W);
    const auto range = [&](int c) { return range_end > 0 && first + c >= range_end ? 1 : 0; };
    for (int g = 0; g < groups; ++g) {
      std::copy(arm_flags_.begin(), arm_flags_.begin() + W, flags.begin() + g * W);
      for (int c = 0; c < used; ++c) {
        size_t& hit = first_hit[g][range(c)];
        if (arm_flags_[c]) hit = std::min(hit, first + c);
      }
    }
    const int others = (team_.size() - W) / groups;
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];  // p < W <= q: a copy and another arm, in copy order
      const int g = groups == 1 || q - W < others ? 0 : 1;  // groups <= 2
      char& flag = flags[g * W + p];
      if (p >= used || flag) continue;
      size_t& hit = first_hit[g][range(p)];
      if (range_end > 0 && hit < first + p) continue;  // an earlier sample of its range collides
      if (arm_boxes_meet(p, q) && arms_hit(a)) {
        flag = 1;
        hit = std::min(hit, first + p);
      }
    }
  }

  // For a checker over copies of a team (`group` arms each, arm pairs only within a copy):
  // copy_hit[c] is whether copy c collides anywhere. One stage 1 for every lane; the arm pairs of
  // a copy already found colliding are skipped.
  void copy_verdicts(const TeamConfiguration& Q, int group, std::vector<char>& copy_hit) {
    ++checks_;
    prepare(Q);
    arm_flags_.assign(team_.size(), 0);
    for (int block = 0; block < blocks_; ++block) block_self_or_ground_hit(block, arm_flags_.data(), group);
    const int copies = team_.size() / group;
    copy_hit.assign(copies, 0);
    for (int arm = 0; arm < team_.size(); ++arm) copy_hit[arm / group] |= arm_flags_[arm];
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      if (copy_hit[p / group]) continue;
      if (arm_boxes_meet(p, q) && arms_hit(a)) copy_hit[p / group] = 1;
    }
  }

  bool in_collision(const TeamConfiguration& Q) override {
    ++checks_;
    // Block by block, so that a collision within the first block skips the others' kinematics.
    begin_query(Q);
    for (int block = 0; block < blocks_; ++block) {
      prepare_block(block, Q);
      if (block_self_or_ground_hit(block, nullptr)) return true;
    }
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      if (arm_boxes_meet(p, q) && arms_hit(a)) return true;
    }
    return false;
  }

  // The frames come from this query's kinematics (the vectorized ones of every prepared block
  // when confirming), so the pose costs a copy; frames past the collision frames cannot.
  bool in_collision_with_pose(const TeamConfiguration& Q, int frame, std::vector<Transform>& poses) override {
    check_pose_frame(team_.model(), frame);
    if (frame >= team_.model().collision_frame_count()) return CollisionChecker::in_collision_with_pose(Q, frame, poses);
    const bool hit = in_collision(Q);
    poses.resize(team_.size());
    for (int arm = 0; arm < team_.size(); ++arm) poses[arm] = frame_pose(arm, frame);
    return hit;
  }

  bool colliding_arms(const TeamConfiguration& Q, std::vector<char>& colliding) override {
    ++checks_;
    prepare(Q);
    colliding.assign(team_.size(), 0);
    for (int block = 0; block < blocks_; ++block) block_self_or_ground_hit(block, colliding.data());
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      if (colliding[p] && colliding[q]) continue;
      if (arm_boxes_meet(p, q) && arms_hit(a)) colliding[p] = colliding[q] = 1;
    }
    return std::any_of(colliding.begin(), colliding.end(), [](char c) { return c != 0; });
  }

  double min_distance(const TeamConfiguration& Q) override { return distance(Q, false); }
  double arm_distance(const TeamConfiguration& Q) override { return distance(Q, true); }
  double arm_distance_within(const TeamConfiguration& Q, double cap) override {
    return distance(Q, true, std::isnan(cap) ? std::numeric_limits<double>::infinity() : cap);
  }

 private:
  // min_distance, or with arms_only arm_distance (no self pairs, no ground); with a finite
  // `cap`, exact where the distance is <= cap and some value above cap elsewhere.
  double distance(const TeamConfiguration& Q, bool arms_only, double cap = std::numeric_limits<double>::infinity()) {
    ++checks_;
    prepare(Q);
    if (confirm_) return exact_min_distance(arms_only, cap);
    double best = std::numeric_limits<double>::infinity();
    const int C = caps_.per_arm;
    make_pair_lists();
    if (!arms_only) {
      for (int arm = 0; arm < team_.size(); ++arm) {
        for (int g : caps_.ground_capsules) best = std::min(best, ground_gap(arm, g));
      }
      best = std::min(best, pairs_min_distance(self_pairs_, 0, self_pairs_.size()));
    }
    // Disjoint boxes bound the separation from below by their gap, so an arm pair whose boxes
    // are farther apart than the best distance so far cannot lower it. Overlapping boxes bound
    // nothing (the capsules may interpenetrate), so such pairs are always computed.
    const int block = C * C;
    for (size_t a = 0; a < caps_.arm_pairs.size(); ++a) {
      const auto [p, q] = caps_.arm_pairs[a];
      const double lower_bound = arm_box_gap(p, q);
      if (lower_bound > 0 && (lower_bound >= best || lower_bound > cap)) continue;
      best = std::min(best, pairs_min_distance(cross_pairs_, a * block, block));
    }
    return best;
  }

  // The capsule pair lists of the capsule model's distance queries, made on first use (an env
  // or a planner that only asks for verdicts never needs them, and a team's checker is made
  // per episode).
  void make_pair_lists() {
    if (pair_lists_made_) return;
    pair_lists_made_ = true;
    const int C = caps_.per_arm;
    for (int arm = 0; arm < team_.size(); ++arm) {
      for (auto [a, b] : caps_.self_pairs) self_pairs_.add(offset(arm, a), offset(arm, b), a, b, self_radius_);
    }
    for (auto [p, q] : caps_.arm_pairs) {
      for (int a = 0; a < C; ++a) {
        for (int b = 0; b < C; ++b) cross_pairs_.add(offset(p, a), offset(q, b), a, b, radius_);
      }
    }
  }

  // The checker over `copies` copies of this team (arm pairs only within a copy) that
  // motion_in_collision and in_collision_batch query with several configurations at once.
  void make_batch(int copies) {
    if (batch_) return;
    const int n = team_.size();
    std::vector<Pose> poses;
    for (int c = 0; c < copies; ++c) {
      for (int arm = 0; arm < n; ++arm) poses.push_back(team_.base_pose(arm));
    }
    batch_ = std::make_unique<NativeChecker>(Team(team_.model(), poses), confirm_, n, -1, own_model());
    batch_q_.resize(static_cast<Eigen::Index>(copies) * n, kDof);
  }

  // Offset of capsule c of arm `arm` in the kinematics' capsule data, and its coordinate k (ax,
  // ay, az, bx, by, bz).
  size_t offset(int arm, int c) const { return kin_.capsule_index(arm, c); }
  double coordinate(size_t off, int k) const { return capsules_[off + static_cast<size_t>(k) * TeamKinematics::kLanes]; }

  // Stage 1 for configuration Q: kinematics, capsule boxes and arm boxes. Float copies are
  // made later, per arm, when an arm pair needs them.
  void prepare(const TeamConfiguration& Q) {
    begin_query(Q);
    for (int block = 0; block < blocks_; ++block) prepare_block(block, Q);
  }
  // Checks Q, binds this query's buffers and marks every arm's float copies stale.
  void begin_query(const TeamConfiguration& Q) {
    check_team_configuration(team_.size(), Q);
    bind_scratch();
    std::fill(loaded_.begin(), loaded_.end(), 0);
    query_ = &Q;
    query_exact_ = false;
    query_gjk_ = false;
    if (++stamp_ == 0) {
      // The stamps wrapped around: forget every cached result.
      for (auto* v : {&arm_stamp_, &self_stamp_, &ground_stamp_, &rows_stamp_}) std::fill(v->begin(), v->end(), 0u);
      stamp_ = 1;
    }
  }

  // Exact confirmation. Frames of an arm: those prepare_block kept (every arm of a prepared
  // block), else by forward_kinematics.
  const ArmData& arm_frames(int arm) {
    if (arm_stamp_[arm] != stamp_) {
      if (rows_stamp_[arm / W] == stamp_) {
        const double* rows = block_rows(arm / W);
        for (int f = 0; f < team_.model().collision_frame_count(); ++f) {
          arm_frames_[arm].frames[f] = TeamKinematics::frame_of(rows, f, arm % W);
        }
      } else {
        forward_kinematics(team_.model(), team_.base(arm), query_->row(arm).transpose(), arm_frames_[arm],
                           team_.model().collision_frame_count());
      }
      arm_stamp_[arm] = stamp_;
    }
    return arm_frames_[arm];
  }
  // Frame `frame` (a collision frame) of an arm at this query: arm_frames(arm).frames[frame],
  // without copying the arm's other frames out of its block's rows.
  Transform frame_pose(int arm, int frame) {
    if (arm_stamp_[arm] != stamp_ && rows_stamp_[arm / W] == stamp_) {
      return TeamKinematics::frame_of(block_rows(arm / W), frame, arm % W);
    }
    return arm_frames(arm).frames[frame];
  }
  // A block's frames in the kinematics' row layout (with confirmation; see prepare_block).
  double* block_rows(int block) { return frame_rows_.data() + static_cast<size_t>(block) * kin_.frame_row_doubles(); }
  // A frame's polytope between arms (the team's model), and against its own arm and the ground.
  const ConvexSpec& convex(int frame) const { return team_.model().convexes()[team_.model().convex_of_frame(frame)]; }
  const ConvexSpec& own_convex(int frame) const { return self_model_->convexes()[self_model_->convex_of_frame(frame)]; }
  // The own model where it is not the team's (see the constructor), else null.
  const ArmModel* own_model() const { return self_model_ == &team_.model() ? nullptr : self_model_; }
  void note_exact() {
    if (!query_exact_) query_exact_ = true, ++exact_queries_;
  }
  // Counts the query once among those that ran a GJK search.
  void note_gjk() {
    if (!query_gjk_) query_gjk_ = true, ++gjk_queries_;
  }
  // Whether the polytopes of the links of capsules a and b of one arm touch.
  bool confirm_self(int arm, int a, int b) {
    const int fa = cap_frame_[a], fb = cap_frame_[b];
    const size_t key = (static_cast<size_t>(arm) * frame_count_ + fa) * frame_count_ + fb;
    if (self_stamp_[key] != stamp_) {
      self_stamp_[key] = stamp_;
      // The joint-space bound first: a positive one proves the links apart (no exact test).
      const SelfPairBounds::Table* table = bounds_ ? bounds_->table(fa, fb) : nullptr;
      if (table && table->lower_bound(query_->row(arm).data()) > 0) {
        self_result_[key] = 0;
        return false;
      }
      note_exact();
      const ArmData& d = arm_frames(arm);
      bool searched;
      self_result_[key] = touch(own_convex(fa), d.frames[fa], own_convex(fb), d.frames[fb], self_axis_[key], searched);
      if (searched) note_gjk();
    }
    return self_result_[key] != 0;
  }
  // Whether the polytope of the link of capsule c of an arm touches the ground.
  bool confirm_ground(int arm, int c) {
    const int f = cap_frame_[c];
    const size_t key = static_cast<size_t>(arm) * frame_count_ + f;
    if (ground_stamp_[key] != stamp_) {
      note_exact();
      const Transform& T = arm_frames(arm).frames[f];
      ground_result_[key] = convex_box_bottom(own_convex(f), T) <= caps_.ground_height &&
                            convex_height_above(own_convex(f), T, caps_.ground_height) <= 0;
      ground_stamp_[key] = stamp_;
    }
    return ground_result_[key] != 0;
  }
  // Whether the polytopes of the links of capsule a of arm p and capsule b of arm q touch
  // (arm pair `pair` of caps_.arm_pairs). The cache holds one arm pair at a time
  // (begin_arm_pair).
  bool confirm_cross(size_t pair, int p, int a, int q, int b) {
    const int fa = cap_frame_[a], fb = cap_frame_[b];
    const size_t key = static_cast<size_t>(fa) * frame_count_ + fb;
    if (cross_stamp_[key] != cross_now_) {
      note_exact();
      bool searched;
      const size_t block = static_cast<size_t>(frame_count_) * frame_count_;
      // A sweep's copies are one arm at consecutive samples: they share the axes kept against
      // each other arm, so that each sample starts from the last one's.
      const size_t slot = sweep_split_ >= 0 ? static_cast<size_t>(q) : pair;
      if (cross_axis_.size() < (slot + 1) * block) {
        // Kept axes of the slots up to this one, made on first use (NaN: none yet).
        cross_axis_.resize((slot + 1) * block, Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
      }
      cross_result_[key] = touch(convex(fa), arm_frames(p).frames[fa], convex(fb), arm_frames(q).frames[fb],
                                 cross_axis_[slot * block + key], searched);
      if (searched) note_gjk();
      cross_stamp_[key] = cross_now_;
    }
    return cross_result_[key] != 0;
  }
  // Whether the inflated polytopes touch (convex_touch). Two cheap proofs of separation come
  // first: the links' boxes (15 separating axes), then the axis that last separated this pair,
  // kept in A's frame (`axis`, NaN when none): consecutive queries of an env or a planner's
  // edge move the links little, so it usually still separates them, for the price of two
  // support scans instead of a GJK search, which otherwise starts from it.
  // `searched` is set when a GJK search ran (the boxes and the kept axis did not settle it).
  static bool touch(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB, Vec3& axis,
                    bool& searched) {
    searched = false;
    if (convex_boxes_apart(A, TA, B, TB)) return false;
    const double reach = A.margin + B.margin;
    const bool cached = !std::isnan(axis.x());
    const Vec3 world = cached ? Vec3(TA.R * axis) : Vec3::Zero();
    if (cached && convex_gap_along(A, TA, B, TB, world) > reach) return false;
    Vec3 direction;
    searched = true;
    const double d = convex_distance(A, TA, B, TB, reach, reach, &direction, cached ? &world : nullptr);
    if (d > reach && direction.norm() > 0) axis = TA.R.transpose() * direction.normalized();
    return d <= reach;
  }
  void begin_arm_pair() {
    if (++cross_now_ == 0) {
      std::fill(cross_stamp_.begin(), cross_stamp_.end(), 0u);
      cross_now_ = 1;
    }
  }
  // The lanes of `lanes` (bits of a block's arms) whose contact `confirmed(arm)` confirms.
  template <typename Confirm>
  static unsigned confirmed_lanes(unsigned lanes, int block, Confirm&& confirmed) {
    unsigned out = 0;
    for (unsigned m = lanes; m; m &= m - 1) {
      const int k = __builtin_ctz(m);
      if (confirmed(block * W + k)) out |= 1u << k;
    }
    return out;
  }

  // The exact signed distance (see CollisionChecker::min_distance) after prepare: every link
  // pair that may collide gets its capsules' smallest signed distance, a lower bound of its
  // polytopes' (the capsules contain them); pairs are then computed exactly in the order of
  // their bounds until the next bound is no smaller than the best distance. With arms_only,
  // only pairs of two different arms (arm_distance).
  double exact_min_distance(bool arms_only, double cap = std::numeric_limits<double>::infinity()) {
    std::vector<Candidate>& cand = candidates_;
    cand.clear();
    const int C = caps_.per_arm, F = frame_count_;
    constexpr double inf = std::numeric_limits<double>::infinity();
    std::vector<double>& lb = frame_bounds_;
    auto gather = [&](int p, int q, bool self) {
      lb.assign(static_cast<size_t>(F) * F, inf);
      // With a cap, capsule pairs whose boxes (which hold the capsules) are farther apart than
      // it bound nothing below the cap: a box test instead of the segment distance.
      const double* box_p = block_box(p / W) + p % W;
      const double* box_q = block_box(q / W) + q % W;
      const double cap2 = std::max(cap, 0.0) * std::max(cap, 0.0);
      auto add = [&](int a, int b) {
        if (cap < inf) {
          double gap2 = 0;
          for (int i = 0; i < 3; ++i) {
            const double g = std::max(box_p[(a * kBoxRows + i) * W] - box_q[(b * kBoxRows + 3 + i) * W],
                                      box_q[(b * kBoxRows + i) * W] - box_p[(a * kBoxRows + 3 + i) * W]);
            if (g > 0) gap2 += g * g;
          }
          if (gap2 > cap2) return;
        }
        const double rr = self ? self_radius_[a] + self_radius_[b] : radius_[a] + radius_[b];
        const double d = std::sqrt(pair_distance_squared(capsules_, offset(p, a), offset(q, b), TeamKinematics::kLanes, a, b)) - rr;
        double& slot = lb[static_cast<size_t>(cap_frame_[a]) * F + cap_frame_[b]];
        slot = std::min(slot, d);
      };
      if (self) {
        for (auto [a, b] : caps_.self_pairs) add(a, b);
      } else {
        for (int a = 0; a < C; ++a) {
          for (int b = 0; b < C; ++b) add(a, b);
        }
      }
      for (int fa = 0; fa < F; ++fa) {
        for (int fb = 0; fb < F; ++fb) {
          const double d = lb[static_cast<size_t>(fa) * F + fb];
          if (d < inf) cand.push_back({d, p, fa, q, fb});
        }
      }
    };
    for (int arm = 0; arm < team_.size() && !arms_only; ++arm) {
      std::vector<double>& ground = ground_bounds_;
      ground.assign(F, inf);
      for (int g : caps_.ground_capsules) ground[cap_frame_[g]] = std::min(ground[cap_frame_[g]], ground_gap(arm, g));
      for (int f = 0; f < F; ++f) {
        if (ground[f] < inf) cand.push_back({ground[f], arm, f, -1, -1});
      }
      gather(arm, arm, true);
    }
    for (auto [p, q] : caps_.arm_pairs) {
      // Disjoint arm boxes farther apart than the cap: every link pair of theirs is too.
      // (Boxes that meet bound nothing, whatever the cap: the arms may interpenetrate.)
      if (cap < inf && arm_box_gap(p, q) > std::max(cap, 0.0)) continue;
      gather(p, q, false);
    }
    std::sort(cand.begin(), cand.end(), [](const Candidate& x, const Candidate& y) { return x.bound < y.bound; });
    double best = inf;
    for (const Candidate& c : cand) {
      // The bounds are sorted: past the best so far, or past the cap, none can lower the answer
      // below the cap.
      if (c.bound >= best || c.bound > cap) break;
      note_exact();
      note_gjk();
      const ArmData& dp = arm_frames(c.p);
      // A self pair's links, and a link against the ground, are the own model's polytopes.
      const bool own = c.q == c.p;
      const double d = c.q < 0 ? convex_height_above(own_convex(c.fa), dp.frames[c.fa], caps_.ground_height)
                               : convex_signed_distance(own ? own_convex(c.fa) : convex(c.fa), dp.frames[c.fa],
                                                        own ? own_convex(c.fb) : convex(c.fb), arm_frames(c.q).frames[c.fb]);
      best = std::min(best, d);
    }
    return best;
  }
  // Stage 1 for one block of arms (after begin_query).
  void prepare_block(int block, const TeamConfiguration& Q) {
    // With confirmation, the block's frames are kept for the exact tests: a block of several
    // arms leaves them in its rows (arm_frames copies an arm's out when an exact test needs
    // them), a lone arm's come from forward_kinematics into its ArmData.
    ArmData* frames = confirm_ ? arm_frames_.data() + block * W : nullptr;
    double* rows = confirm_ ? block_rows(block) : nullptr;
    kin_.compute_block(block, Q, capsules_ + block * kin_.block_capsule_doubles(), frames, rows);
    if (frames) {
      const int first = block * W, count = std::min(W, team_.size() - first);
      if (count == 1) {
        arm_stamp_[first] = stamp_;
      } else {
        rows_stamp_[block] = stamp_;
      }
    }
    block_boxes(block);
  }

  // Capsule coordinate rows of a block (capsule c's coordinate k at (c * 6 + k) * W) and its
  // box rows (capsule c's lo x, y, z then hi x, y, z at (c * kBoxRows + k) * W).
  const double* block_capsules(int block) const { return capsules_ + kin_.capsule_index(block * W, 0); }
  double* block_box(int block) const { return boxes_ + static_cast<size_t>(block) * caps_.per_arm * kBoxRows * W; }

  // Per-query buffers, per thread and shared by every native checker of that thread: a query
  // writes each before reading it, so nothing carries over between queries, and many checkers
  // (one per env) share one set that stays in the L1 cache instead of evicting each other's.
  struct Scratch {
    std::vector<double, Eigen::aligned_allocator<double>> capsules, boxes, suffix;
    std::vector<float> boxes_f;
  };
  template <typename Vector>
  static auto* at_least(Vector& v, size_t n) {
    if (v.size() < n) v.resize(n);
    return v.data();
  }
  // Points this checker's buffers into the thread's scratch, growing it as needed.
  void bind_scratch() {
    thread_local Scratch scratch;
    const int C = caps_.per_arm;
    capsules_ = at_least(scratch.capsules, kin_.capsule_doubles());
    boxes_ = at_least(scratch.boxes, static_cast<size_t>(blocks_) * C * kBoxRows * W);
    suffix_boxes_ = at_least(scratch.suffix, static_cast<size_t>(C) * kBoxRows * W);
    const size_t rows = static_cast<size_t>(team_.size()) * stride_;
    float* f = at_least(scratch.boxes_f, kBoxRows * rows);
    flox_ = f, floy_ = f + rows, floz_ = f + 2 * rows, fhix_ = f + 3 * rows, fhiy_ = f + 4 * rows, fhiz_ = f + 5 * rows;
  }

  // Boxes of every capsule of a block's arms (widened by kBoxSlack), and the arms' boxes.
  void block_boxes(int block) {
    const int C = caps_.per_arm;
    const double* X = block_capsules(block);
    double* B = block_box(block);
    alignas(64) double lo[3][W], hi[3][W];
    for (int i = 0; i < 3; ++i) std::fill(lo[i], lo[i] + W, std::numeric_limits<double>::infinity());
    for (int i = 0; i < 3; ++i) std::fill(hi[i], hi[i] + W, -std::numeric_limits<double>::infinity());
    for (int c = 0; c < C; ++c) {
      const double rad = radius_[c] + kBoxSlack;
      for (int i = 0; i < 3; ++i) {
        const double *a = X + (c * 6 + i) * W, *b = X + (c * 6 + 3 + i) * W;
        double *l = B + (c * kBoxRows + i) * W, *h = B + (c * kBoxRows + 3 + i) * W;
#pragma omp simd
        for (int k = 0; k < W; ++k) {
          l[k] = std::min(a[k], b[k]) - rad, h[k] = std::max(a[k], b[k]) + rad;
          lo[i][k] = std::min(lo[i][k], l[k]), hi[i][k] = std::max(hi[i][k], h[k]);
        }
      }
    }
    const int first = block * W, count = std::min(W, team_.size() - first);
    for (int k = 0; k < count; ++k) {
      arm_lo_[first + k] = Vec3(lo[0][k], lo[1][k], lo[2][k]);
      arm_hi_[first + k] = Vec3(hi[0][k], hi[1][k], hi[2][k]);
    }
  }

  // Bit k set where v[k] < bound.
  static unsigned lanes_below(const double* v, double bound) {
#ifdef __AVX512F__
    return _mm512_cmp_pd_mask(_mm512_load_pd(v), _mm512_set1_pd(bound), _CMP_LT_OQ);
#elif defined(__AVX__)
    static_assert(W == 8, "two AVX registers of doubles per row");
    const __m256d b = _mm256_set1_pd(bound);
    return static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(_mm256_loadu_pd(v), b, _CMP_LT_OQ))) |
           static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(_mm256_loadu_pd(v + 4), b, _CMP_LT_OQ))) << 4;
#else
    unsigned m = 0;
    for (int k = 0; k < W; ++k) m |= static_cast<unsigned>(v[k] < bound) << k;
    return m;
#endif
  }

  // Bit k set where lane k's box a meets its box b (stage 1 box rows) and lane k holds an arm.
  static unsigned lane_boxes_meet(const double* a, const double* b, unsigned valid) {
#ifdef __AVX512F__
    static_assert(W == 8, "one AVX-512 register of doubles per row");
    // Compare masks chained and tested at once (an OR reduction over the lanes would need a
    // horizontal shuffle sequence).
    __mmask8 m = static_cast<__mmask8>(valid);
    for (int i = 0; i < 3; ++i) {
      m = _mm512_mask_cmp_pd_mask(m, _mm512_load_pd(a + i * W), _mm512_load_pd(b + (3 + i) * W), _CMP_LE_OQ);
      m = _mm512_mask_cmp_pd_mask(m, _mm512_load_pd(b + i * W), _mm512_load_pd(a + (3 + i) * W), _CMP_LE_OQ);
    }
    return m;
#elif defined(__AVX__)
    // Four lanes per register; per coordinate i, lo of each box <= hi of the other, the compares
    // of a half joined by AND and its sign bits read at once.
    unsigned m = 0;
    for (int h = 0; h < W; h += 4) {
      const auto overlap = [&](int i) {
        return _mm256_and_pd(_mm256_cmp_pd(_mm256_loadu_pd(a + i * W + h), _mm256_loadu_pd(b + (3 + i) * W + h), _CMP_LE_OQ),
                             _mm256_cmp_pd(_mm256_loadu_pd(b + i * W + h), _mm256_loadu_pd(a + (3 + i) * W + h), _CMP_LE_OQ));
      };
      const __m256d meet = _mm256_and_pd(overlap(0), _mm256_and_pd(overlap(1), overlap(2)));
      m |= static_cast<unsigned>(_mm256_movemask_pd(meet)) << h;
    }
    return m & valid;
#else
    // Without branches (& rather than &&), so that the compiler may vectorize the lanes.
    unsigned m = 0;
    for (int k = 0; k < W; ++k) {
      const bool meet = (a[k] <= b[3 * W + k]) & (b[k] <= a[3 * W + k]) & (a[W + k] <= b[4 * W + k]) &
                        (b[W + k] <= a[4 * W + k]) & (a[2 * W + k] <= b[5 * W + k]) & (b[2 * W + k] <= a[5 * W + k]);
      m |= static_cast<unsigned>(meet) << k;
    }
    return m & valid;
#endif
  }

  // Squared distance of the capsules at offsets i and j (stride: doubles between coordinate
  // rows) with capsule indices ci and cj: one formula for every query, so that in_collision and
  // min_distance agree exactly.
  double pair_distance_squared(const double* X, size_t i, size_t j, size_t stride, int ci, int cj) const {
    const double *P = X + i, *R = X + j;
    return segment_distance_squared_inv(P[0], P[stride], P[2 * stride], P[3 * stride], P[4 * stride], P[5 * stride],
                                        inv_len2_[ci], R[0], R[stride], R[2 * stride], R[3 * stride], R[4 * stride],
                                        R[5 * stride], inv_len2_[cj]);
  }

  // Union of box rows a and b into out (any of them may coincide).
  static void box_union(const double* a, const double* b, double* out) {
#pragma omp simd
    for (int k = 0; k < 3 * W; ++k) {
      out[k] = std::min(a[k], b[k]);
      out[3 * W + k] = std::max(a[3 * W + k], b[3 * W + k]);
    }
  }

  // Ground and self collisions of a block's arms, eight arms per vector op. With flags, sets
  // flags[arm] for every colliding arm of the block; without, stops at the first collision.
  // Returns whether any arm of the block collides.
  // With group > 0 (copy_verdicts: copies of `group` arms in a block), a hit marks every lane of
  // its copy, so the rest of a copy already found colliding is not tested.
  bool block_self_or_ground_hit(int block, char* flags, int group = 0) {
    const int C = caps_.per_arm;
    auto spread = [group](unsigned lanes) {
      if (group <= 0 || !lanes) return lanes;
      const unsigned copy = (1u << group) - 1;
      unsigned out = 0;
      for (int first = 0; first + group <= W; first += group) {
        if (lanes & (copy << first)) out |= copy << first;
      }
      return out;
    };
    const double* X = block_capsules(block);
    const double* B = block_box(block);
    auto box = [&](int c) { return B + static_cast<size_t>(c) * kBoxRows * W; };
    const unsigned valid = lane_valid_[block];
    unsigned hit = 0;
    // The same expression as ground_gap, so that in_collision and min_distance agree exactly.
    for (int g : caps_.ground_capsules) {
      const double *az = X + (g * 6 + 2) * W, *bz = X + (g * 6 + 5) * W;
      alignas(64) double gap[W];
#pragma omp simd
      for (int k = 0; k < W; ++k) gap[k] = std::min(az[k], bz[k]) - self_radius_[g] - caps_.ground_height;
      unsigned touch = lanes_below(gap, 0.0) & valid & ~hit;
      if (confirm_ && touch) touch = confirmed_lanes(touch, block, [&](int arm) { return confirm_ground(arm, g); });
      hit |= spread(touch);
    }
    if (hit && !flags) return true;
    // Suffix boxes: suffix_boxes_[s] bounds capsules s .. C-1.
    double* S = suffix_boxes_;
    auto suffix = [&](int c) { return S + static_cast<size_t>(c) * kBoxRows * W; };
    if (suffix_from_ < C) {
      std::copy(box(C - 1), box(C - 1) + kBoxRows * W, suffix(C - 1));
      for (int c = C - 2; c >= suffix_from_; --c) box_union(box(c), suffix(c + 1), suffix(c));
    }
    alignas(64) double partners[kBoxRows * W];
    for (const SelfRow& row : self_rows_) {
      const int a = row.capsule;
      // The row's capsule against the box of all its partners, then against each partner.
      const double* pb = partners;
      if (row.suffix >= 0) {
        pb = suffix(row.suffix);
      } else {
        const int b0 = caps_.self_pairs[row.first_pair].second;
        std::copy(box(b0), box(b0) + kBoxRows * W, partners);
        for (size_t u = 1; u < row.count; ++u) box_union(box(caps_.self_pairs[row.first_pair + u].second), partners, partners);
      }
      const unsigned near = lane_boxes_meet(box(a), pb, valid & ~hit);
      if (!near) continue;
      for (size_t pair = row.first_pair; pair < row.first_pair + row.count; ++pair) {
        const int b = caps_.self_pairs[pair].second;
        const unsigned meet = lane_boxes_meet(box(a), box(b), near & ~hit);
        if (!meet) continue;
        const double rr2 = self_rr2_[pair];
        alignas(64) double d2[W];
#pragma omp simd
        for (int k = 0; k < W; ++k) d2[k] = pair_distance_squared(X, a * 6 * W + k, b * 6 * W + k, W, a, b);
        unsigned touch = lanes_below(d2, rr2) & meet;
        if (confirm_ && touch) touch = confirmed_lanes(touch, block, [&](int arm) { return confirm_self(arm, a, b); });
        hit |= spread(touch);
        if (hit && !flags) return true;
      }
    }
    if (flags) {
      for (int k = 0; k < W; ++k) {
        if (hit >> k & 1u) flags[block * W + k] = 1;
      }
    }
    return hit != 0;
  }

  // Whether the boxes of arms p and q meet (else their capsules cannot touch).
  // The gap between the boxes of arms p and q (0 where they meet): a lower bound of the arms'
  // separation where it is positive.
  double arm_box_gap(int p, int q) const {
    return (arm_lo_[p] - arm_hi_[q]).cwiseMax(arm_lo_[q] - arm_hi_[p]).cwiseMax(0.0).norm();
  }
  bool arm_boxes_meet(int p, int q) const {
    return !((arm_lo_[p].array() > arm_hi_[q].array()).any() || (arm_lo_[q].array() > arm_hi_[p].array()).any());
  }

  // Float copies of one arm's capsule boxes (stage 1's double boxes), once per configuration,
  // in the arm-major layout of stage 3.
  void load_arm(int arm) {
    if (loaded_[arm]) return;
    loaded_[arm] = 1;
    const int C = caps_.per_arm;
    const size_t f0 = static_cast<size_t>(arm) * stride_;
    const double* B = block_box(arm / W) + arm % W;
    float* rows[kBoxRows] = {flox_ + f0, floy_ + f0, floz_ + f0, fhix_ + f0, fhiy_ + f0, fhiz_ + f0};
    // Widened by the screening margin, so float rounding can only make them larger.
    for (int c = 0; c < C; ++c) {
      for (int i = 0; i < 3; ++i) {
        rows[i][c] = static_cast<float>(B[(c * kBoxRows + i) * W]) - kScreenMargin;
        rows[3 + i][c] = static_cast<float>(B[(c * kBoxRows + 3 + i) * W]) + kScreenMargin;
      }
    }
    // Padding lanes: empty boxes, which meet nothing.
    for (int c = C; c < stride_; ++c) {
      for (int i = 0; i < 3; ++i) rows[i][c] = 1e30f, rows[3 + i][c] = -1e30f;
    }
  }

  double ground_gap(int arm, int c) const {
    const size_t o = offset(arm, c);
    return std::min(coordinate(o, 2), coordinate(o, 5)) - self_radius_[c] - caps_.ground_height;
  }

  // Bit c set where the float box of capsule c of arm `arm` meets the box [lo, hi]: one
  // vector op per 16 capsules (compares only).
  LaneMask capsules_meeting_box(int arm, const float* lo, const float* hi) const {
    LaneMask mask = 0;
#if !defined(__AVX512F__) && defined(__AVX__)
    const __m256 lx = _mm256_set1_ps(lo[0]), ly = _mm256_set1_ps(lo[1]), lz = _mm256_set1_ps(lo[2]);
    const __m256 hx = _mm256_set1_ps(hi[0]), hy = _mm256_set1_ps(hi[1]), hz = _mm256_set1_ps(hi[2]);
#endif
    for (int block = 0; block < stride_; block += kLanes) {
      const size_t o = static_cast<size_t>(arm) * stride_ + block;
      const float *qlx = flox_ + o, *qly = floy_ + o, *qlz = floz_ + o;
      const float *qhx = fhix_ + o, *qhy = fhiy_ + o, *qhz = fhiz_ + o;
#ifdef __AVX512F__
      static_assert(kLanes == 16, "one AVX-512 register of floats per row");
      __mmask16 m = _mm512_cmp_ps_mask(_mm512_set1_ps(lo[0]), _mm512_loadu_ps(qhx), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hi[0]), _mm512_loadu_ps(qlx), _CMP_GE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(lo[1]), _mm512_loadu_ps(qhy), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hi[1]), _mm512_loadu_ps(qly), _CMP_GE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(lo[2]), _mm512_loadu_ps(qhz), _CMP_LE_OQ);
      m = _mm512_mask_cmp_ps_mask(m, _mm512_set1_ps(hi[2]), _mm512_loadu_ps(qlz), _CMP_GE_OQ);
      mask |= static_cast<LaneMask>(m) << block;
#elif defined(__AVX__)
      static_assert(kLanes == 16, "two AVX registers of floats per row");
      for (int h = 0; h < kLanes; h += 8) {
        __m256 m = _mm256_and_ps(_mm256_cmp_ps(lx, _mm256_loadu_ps(qhx + h), _CMP_LE_OQ),
                                 _mm256_cmp_ps(hx, _mm256_loadu_ps(qlx + h), _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(ly, _mm256_loadu_ps(qhy + h), _CMP_LE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(hy, _mm256_loadu_ps(qly + h), _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(lz, _mm256_loadu_ps(qhz + h), _CMP_LE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(hz, _mm256_loadu_ps(qlz + h), _CMP_GE_OQ));
        mask |= static_cast<LaneMask>(static_cast<unsigned>(_mm256_movemask_ps(m))) << (block + h);
      }
#else
      // Without branches (& rather than &&), so that the compiler may vectorize the lanes.
      for (int k = 0; k < kLanes; ++k) {
        const bool meet = (lo[0] <= qhx[k]) & (hi[0] >= qlx[k]) & (lo[1] <= qhy[k]) & (hi[1] >= qly[k]) &
                          (lo[2] <= qhz[k]) & (hi[2] >= qlz[k]);
        mask |= static_cast<LaneMask>(meet) << (block + k);
      }
#endif
    }
    return mask;
  }

  // Arms p and q, whose boxes meet. Candidate capsule pairs are narrowed by boxes: p's
  // capsules whose boxes meet q's box, each against q's capsules whose boxes meet both p's box
  // and its own; only those pairs get the exact test. In free configurations of neighbouring
  // arms a handful of pairs remain of the C * C.
  bool arms_hit(size_t pair) {
    const auto [p, q] = caps_.arm_pairs[pair];
    load_arm(p);
    load_arm(q);
    // An arm's box in float (its capsules' float boxes carry the screening margin).
    auto meeting_arm_box = [&](int arm, int other) {
      const Eigen::Vector3f lo = arm_lo_[other].cast<float>(), hi = arm_hi_[other].cast<float>();
      return capsules_meeting_box(arm, lo.data(), hi.data());
    };
    const LaneMask near_p = meeting_arm_box(q, p);
    if (!near_p) return false;
    if (confirm_) begin_arm_pair();
    for (LaneMask rows = meeting_arm_box(p, q); rows; rows &= rows - 1) {
      const int c = lowest_bit(rows);
      const size_t f = static_cast<size_t>(p) * stride_ + c;
      const float lo[3] = {flox_[f], floy_[f], floz_[f]}, hi[3] = {fhix_[f], fhiy_[f], fhiz_[f]};
      for (LaneMask lanes = capsules_meeting_box(q, lo, hi) & near_p; lanes; lanes &= lanes - 1) {
        const int k = lowest_bit(lanes);
        if (exact_pair_collides(offset(p, c), offset(q, k), c, k) && (!confirm_ || confirm_cross(pair, p, c, q, k))) return true;
      }
    }
    return false;
  }

  // Exact (double) contact test of capsules ci and cj at offsets i and j.
  bool exact_pair_collides(size_t i, size_t j, int ci, int cj) const {
    const double rr = radius_[ci] + radius_[cj];
    return pair_distance_squared(capsules_, i, j, TeamKinematics::kLanes, ci, cj) < rr * rr;
  }

  // Capsule pairs as offsets into the kinematics' rows, with their capsule indices and radius
  // sums.
  struct PairList {
    std::vector<size_t> i, j;
    std::vector<int> ci, cj;
    std::vector<double> rr;
    void add(size_t a, size_t b, int ca, int cb, const std::vector<double>& radius) {
      i.push_back(a), j.push_back(b), ci.push_back(ca), cj.push_back(cb), rr.push_back(radius[ca] + radius[cb]);
    }
    size_t size() const { return i.size(); }
  };

  // The smallest signed separation of pairs [first, first + m) of a list.
  double pairs_min_distance(const PairList& pairs, size_t first, size_t m) const {
    const size_t *I = pairs.i.data() + first, *J = pairs.j.data() + first;
    const int *CI = pairs.ci.data() + first, *CJ = pairs.cj.data() + first;
    const double* rr = pairs.rr.data() + first;
    double best = std::numeric_limits<double>::infinity();
#pragma omp simd reduction(min : best)
    for (size_t k = 0; k < m; ++k) {
      const double d2 = pair_distance_squared(capsules_, I[k], J[k], TeamKinematics::kLanes, CI[k], CJ[k]);
      best = std::min(best, std::sqrt(d2) - rr[k]);
    }
    return best;
  }

  TeamCapsules caps_;  // the pair lists (its coordinate arrays are unused here)
  TeamKinematics kin_;
  // This query's buffers (bind_scratch): capsule coordinates (TeamKinematics layout), stage 1
  // boxes (see block_box), suffix boxes, and stage 3 float boxes (see load_arm).
  double* capsules_ = nullptr;
  double* boxes_ = nullptr;
  double* suffix_boxes_ = nullptr;
  float *flox_ = nullptr, *floy_ = nullptr, *floz_ = nullptr, *fhix_ = nullptr, *fhiy_ = nullptr, *fhiz_ = nullptr;
  std::vector<double> radius_;              // radius of each capsule of the model (the stage 1 boxes' and arm pairs')
  std::vector<double> self_radius_;         // the same in the own model (self and ground tests)
  std::vector<Vec3> arm_lo_, arm_hi_;
  std::vector<unsigned> lane_valid_;  // per block, bit k set where lane k holds an arm
  std::vector<double> self_rr2_;    // squared radius sum of each self pair
  std::vector<double> inv_len2_;    // 1 / squared axis length of each capsule of the model
  // Self pairs (caps_.self_pairs, sorted by first capsule) grouped by first capsule.
  struct SelfRow {
    int capsule;        // the first capsule of the row's pairs
    size_t first_pair;  // index of its first pair in caps_.self_pairs
    size_t count;       // number of pairs
    int suffix;         // s when the partners are exactly capsules s .. C-1, else -1
  };
  std::vector<SelfRow> self_rows_;
  int suffix_from_ = 0;  // the smallest suffix start any row uses (C: none)
  std::vector<char> loaded_;        // whether an arm's float copies are current
  int blocks_ = 0;
  PairList self_pairs_, cross_pairs_;  // see make_pair_lists
  bool pair_lists_made_ = false;
  std::unique_ptr<NativeChecker> batch_;  // copies of the team for batched queries, made on first use
  // The checkers of moving_arm_collisions (copies of the last arm and the others) and of
  // moving_arm_collisions_twice (the others twice), made on first use.
  std::unique_ptr<NativeChecker> sweep_, sweep_twice_;
  TeamConfiguration sweep_twice_q_;
  TeamConfiguration sweep_q_;
  std::vector<char> sweep_flags_;
  TeamConfiguration batch_q_, sample_q_;
  std::vector<char> batch_flags_, arm_flags_;
  std::vector<int> order_;
  int stride_ = 0;
  // Exact confirmation (see the confirm_* functions): per-query caches of link-pair results,
  // valid where their stamp equals the query's.
  bool confirm_ = true;
  const ArmModel* self_model_;  // the model of self and ground contacts (see the constructor)
  int frame_count_ = 0;
  std::vector<int> cap_frame_;            // frame of each capsule
  const TeamConfiguration* query_ = nullptr;
  bool query_exact_ = false;              // whether this query has run an exact test
  bool query_gjk_ = false;                // whether this query has run a GJK search
  unsigned stamp_ = 0, cross_now_ = 0;
  std::vector<ArmData> arm_frames_;
  // With confirmation, each block's frames in the kinematics' row layout (prepare_block), and the
  // query whose they are.
  std::vector<double, Eigen::aligned_allocator<double>> frame_rows_;
  std::vector<unsigned> rows_stamp_;
  std::vector<unsigned> arm_stamp_, self_stamp_, ground_stamp_, cross_stamp_;
  std::vector<char> self_result_, ground_result_, cross_result_;
  // The axis that last separated each self link pair (indexed as self_stamp_) and each link
  // pair of each slot (slot * F * F + fa * F + fb), in the first link's frame: a slot is an arm
  // pair, or in a sweep's checker the other arm (see confirm_cross).
  std::vector<Vec3> self_axis_, cross_axis_;
  int sweep_split_ = -1;  // the split of a checker made with one (copies of one arm before it), else -1
  // exact_min_distance's link pairs with their capsule bounds (q < 0: frame fa of arm p
  // against the ground), and its per-frame bound buffers.
  struct Candidate {
    double bound;
    int p, fa, q, fb;
  };
  std::vector<Candidate> candidates_;
  // Joint-space lower bounds of the self pairs that one or two joints move (with confirmation).
  std::shared_ptr<const SelfPairBounds> bounds_;
  std::vector<double> frame_bounds_, ground_bounds_;
};

}  // namespace

std::unique_ptr<CollisionChecker> make_native_checker(const Team& team, bool confirm) {
  return std::make_unique<NativeChecker>(team, confirm);
}

std::unique_ptr<CollisionChecker> make_native_clearance_checker(const Team& grown_team, const ArmModel& own) {
  return std::make_unique<NativeChecker>(grown_team, true, 0, -1, &own);
}

}  // namespace armada::detail
