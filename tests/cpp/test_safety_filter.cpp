#include "armada/planning/safety_filter.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <memory>
#include <limits>
#include <ostream>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "armada/collision/collision_checker.hpp"
#include "armada/env/multi_arm_env.hpp"
#include "armada/task/task_sampler.hpp"
#include "env_test_util.hpp"

using namespace armada;

namespace {

// Arm i's commanded configuration (its joints plus `action`) with its observed neighbours at
// their current joints (or, with `lead`, extrapolated by that many of their latest steps),
// checked in the world frame: the reference for the filter, which checks the same team in the
// arm's own base frame from the observation alone.
bool arm_flagged(const MultiArmEnv& env, int i, const JointVector& commanded, double clearance, double lead = 0.0) {
  const EnvData& d = env.data();
  const int len = d.sequence_length[i];
  std::vector<Pose> bases;
  TeamConfiguration Q(len, kDof);
  for (int k = 0; k < len; ++k) {
    const int j = d.neighbours[i * d.capacity + k];
    bases.push_back(d.task.base_poses[j]);
    if (j == i) {
      Q.row(k) = commanded.transpose();
    } else {
      // q(t-1) as the observation holds it (floats).
      const JointVector prev = d.q_prev.row(j).transpose().cast<float>().cast<double>();
      Q.row(k) = d.q.row(j) + lead * (d.q.row(j) - prev.transpose());
    }
  }
  const Team team(ArmModel::ur5(), bases);
  auto checker = make_clearance_checker(team, clearance);
  std::vector<char> flags;
  checker->colliding_arms(Q, flags);
  return flags[len - 1] != 0;
}

// The reference's verdict on arm i's segment q -> q + length * action: the end, and with a
// resolution the interior at most that far apart in every joint.
bool segment_flagged(const MultiArmEnv& env, int i, const JointVector& action, double length, double clearance,
                     double lead, double resolution) {
  const JointVector q = env.data().q.row(i).transpose();
  int steps = 1;
  if (resolution > 0) steps = std::max(1, static_cast<int>(std::ceil((length * action).cwiseAbs().maxCoeff() / resolution)));
  for (int k = 1; k <= steps; ++k) {
    if (arm_flagged(env, i, q + (length * k / steps) * action, clearance, lead)) return true;
  }
  return false;
}

// Each value of the option `field` is refused at construction.
void expect_refused(double SafetyFilterOptions::*field, std::initializer_list<double> values) {
  for (double bad : values) {
    SafetyFilterOptions options;
    options.*field = bad;
    EXPECT_THROW(SafetyFilter(ArmModel::ur5(), options), std::invalid_argument) << bad;
  }
}

// Calls visit(env data, observations, lengths, actions) for 8 random team actions on each of 40
// sampled tasks of 2-4 arms (seeds first_seed, first_seed + 1, ...), the env just reset: each
// joint step uniform in (-small, small), in (-large, large) on every other draw.
template <typename Visit>
void for_each_draw(std::mt19937_64& rng, int first_seed, double small, double large, Visit&& visit) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int t = 0; t < 40; ++t) {
    const int n = 2 + t % 3;
    MultiArmEnv env;
    env.reset(sample_task(ArmModel::ur5(), n, false, first_seed + t));
    std::vector<float> o;
    std::vector<std::int32_t> len;
    env.observe(o, len);
    for (int trial = 0; trial < 8; ++trial) {
      TeamConfiguration a(n, kDof);
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < kDof; ++k) a(i, k) = u(rng) * (trial % 2 ? large : small);
      visit(env.data(), o, len, a);
    }
  }
}

}  // namespace

// Over random 2-4 arm tasks, stepped a few times so that the arms are moving, and random
// actions (many of which drive an arm into a neighbour), every factor the filter applies is the
// first of its list that the world-frame reference passes: the clearance test first, contact
// alone where no factor keeps the clearance, and 0 only where every factor collides. With reach
// < 1 the configuration checked is that fraction of the scaled action along it; with a lead the
// neighbours are checked at where their latest step takes them too (falling back to where they
// are), and with a resolution the segment's interior is checked too.
struct FilterCase {
  double reach, lead, resolution;
};

// gtest prints a parameter it cannot print as its bytes: this prints the options.
void PrintTo(const FilterCase& c, std::ostream* os) {
  *os << "reach " << c.reach << ", lead " << c.lead << ", resolution " << c.resolution;
}

// "reach_0p43_lead_3_resolution_0p05": the case's options, readable in the test's name.
std::string case_name(const ::testing::TestParamInfo<FilterCase>& info) {
  const auto number = [](double x) {
    std::string s = std::to_string(x);
    s.erase(s.find_last_not_of('0') + 1);
    if (!s.empty() && s.back() == '.') s.pop_back();
    std::replace(s.begin(), s.end(), '.', 'p');
    return s;
  };
  const FilterCase& c = info.param;
  return "reach_" + number(c.reach) + "_lead_" + number(c.lead) + "_resolution_" + number(c.resolution);
}

class SafetyFilterCases : public ::testing::TestWithParam<FilterCase> {};

TEST_P(SafetyFilterCases, AppliesTheFirstFactorTheWorldFrameCheckPasses) {
  SafetyFilterOptions options;
  options.clearance = 0.02;
  options.scales = {1.0, 0.5, 0.25};
  options.reach = GetParam().reach;
  options.lead = GetParam().lead;
  options.resolution = GetParam().resolution;
  SafetyFilter filter(ArmModel::ur5(), options);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int scaled = 0, stopped = 0, total = 0, differs_from_plain = 0;
  for (int t = 0; t < 36; ++t) {
    const int n = 2 + t % 3;
    MultiArmEnv env;
    env.reset(sample_task(ArmModel::ur5(), n, false, 100 + t));
    // A few steps toward random targets, so that q(t-1) differs from q(t).
    for (int k = 0; k < 2 + t % 2 && !env.data().done; ++k) {
      TeamConfiguration step(n, kDof);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < kDof; ++j) step(i, j) = u(rng);
      env.step(step);
    }
    if (env.data().done) continue;
    std::vector<float> o;
    std::vector<std::int32_t> len;
    env.observe(o, len);
    for (int trial = 0; trial < 6; ++trial) {
      TeamConfiguration a(n, kDof);
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < kDof; ++k) a(i, k) = u(rng) * (trial < 3 ? 1.0 : 0.3);
      TeamConfiguration filtered = a;
      std::vector<double> applied(n, -1.0);
      filter.filter(o.data(), len.data(), n, n, filtered.data(), applied.data());
      for (int i = 0; i < n; ++i) {
        ++total;
        const JointVector ai = a.row(i).transpose();
        const auto first_passing = [&](bool ahead_too, double resolution) {
          for (double clearance : {options.clearance, 0.0}) {
            for (double s : options.scales) {
              const double length = s * options.reach;
              if (segment_flagged(env, i, ai, length, clearance, 0.0, resolution)) continue;
              if (ahead_too && segment_flagged(env, i, ai, length, clearance, options.lead, resolution)) continue;
              return s;
            }
          }
          return 0.0;
        };
        double expected = 0.0;
        if (options.lead > 0 && len[i] > 1) expected = first_passing(true, options.resolution);
        if (expected == 0.0) expected = first_passing(false, options.resolution);
        EXPECT_EQ(applied[i], expected) << "task " << t << " arm " << i;
        for (int k = 0; k < kDof; ++k) EXPECT_DOUBLE_EQ(filtered(i, k), expected * a(i, k));
        scaled += applied[i] < 1;
        stopped += applied[i] == 0;
        differs_from_plain += applied[i] != first_passing(false, 0.0);
      }
    }
  }
  // The draws exercise every branch: untouched, scaled and stopped arms; a lead or a resolution
  // changes some factors.
  EXPECT_GT(scaled, total / 20);
  EXPECT_GT(stopped, 0);
  EXPECT_LT(scaled, total);
  if (options.lead > 0 || options.resolution > 0) {
    EXPECT_GT(differs_from_plain, 0);
  } else {
    EXPECT_EQ(differs_from_plain, 0);
  }
  EXPECT_GT(filter.cached_teams(), 0);
  EXPECT_LE(filter.cached_teams(), SafetyFilter::cache_capacity());
}

INSTANTIATE_TEST_SUITE_P(ReachLeadResolution, SafetyFilterCases,
                         ::testing::Values(FilterCase{1.0, 0.0, 0.0}, FilterCase{0.43, 0.0, 0.0},
                                           FilterCase{1.0, 3.0, 0.0}, FilterCase{1.0, 0.0, 0.05},
                                           FilterCase{0.5, 4.0, 0.05}),
                         case_name);

TEST(SafetyFilterOptions, ListsEveryOptionOnceWithItsMeaning) {
  std::vector<std::string> names;
  SafetyFilterOptions options;
  SafetyFilterOptions::visit_fields([&](const char* name, auto member, const char* description) {
    EXPECT_EQ(std::count(names.begin(), names.end(), name), 0) << name;
    names.emplace_back(name);
    EXPECT_GT(std::string(description).size(), 20u) << name;
    // Each entry names its own member: changing it through the pointer makes the options differ.
    SafetyFilterOptions changed = options;
    using T = std::decay_t<decltype(changed.*member)>;
    if constexpr (std::is_same_v<T, double> || std::is_same_v<T, int>) {
      changed.*member += 1;
    } else if constexpr (std::is_same_v<T, std::string>) {
      changed.*member += "x";
    } else {
      changed.*member = {0.5};
    }
    EXPECT_NE(changed, options) << name;
  });
  EXPECT_EQ(names.size(), 18u);
  EXPECT_EQ(names.front(), "clearance");
  EXPECT_EQ(SafetyFilterOptions{}, SafetyFilterOptions{});
  // Every field is listed: a struct holding only the listed fields is as large as the options
  // (the one int, substeps, padded to the double after it).
  EXPECT_EQ(sizeof(SafetyFilterOptions),
            15 * sizeof(double) + alignof(double) + sizeof(std::vector<double>) + sizeof(std::string));
}

TEST(SafetyFilter, KeepsASafeActionAndStopsOneIntoANeighbour) {
  // Two arms 0.8 m apart at home; some joint step of arm 0 swings it into arm 1.
  using armada::test::at_home;
  using armada::test::base_at;
  using armada::test::make_task;
  MultiArmEnv env;
  env.reset(make_task({base_at(0, 0), base_at(0.8, 0)}, at_home(2), at_home(2)));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  SafetyFilter filter(ArmModel::ur5(), SafetyFilterOptions{});
  TeamConfiguration zero = TeamConfiguration::Zero(2, kDof);
  std::vector<double> applied(2);
  filter.filter(o.data(), len.data(), 2, 2, zero.data(), applied.data());
  EXPECT_EQ(applied[0], 1.0);  // standing still at a free configuration passes
  EXPECT_EQ(applied[1], 1.0);
  // Find a joint step for arm 0 that collides with arm 1 in the world frame.
  bool found = false;
  for (int k = 0; k < 3 && !found; ++k) {
    for (double step : {1.0, -1.0}) {
      JointVector c = env.data().q.row(0).transpose();
      c[k] += step;
      if (!arm_flagged(env, 0, c, 0.0)) continue;
      TeamConfiguration a = TeamConfiguration::Zero(2, kDof);
      a(0, k) = step;
      filter.filter(o.data(), len.data(), 2, 2, a.data(), applied.data());
      EXPECT_LT(applied[0], 1.0);
      EXPECT_DOUBLE_EQ(a(0, k), applied[0] * step);
      EXPECT_EQ(applied[1], 1.0);
      found = true;
      break;
    }
  }
  EXPECT_TRUE(found) << "no joint step of arm 0 reaches arm 1";
}

// With the env's substeps checked, the step a filtered action makes (the env's own joint control,
// the neighbours still) is free of contact at every substep, and keeps from each observed
// neighbour the clearance or, where the arm is nearer it than that now, no less than it is now.
// Checked at the end of the commanded step alone (no substeps, no resolution), some steps touch.
TEST(SafetyFilter, WithTheEnvSubstepsAFilteredStepTouchesNoStillNeighbour) {
  const EnvModel control;  // the env's joint control, whose defaults the options' match
  std::mt19937_64 rng(11);
  int touched[2] = {0, 0}, nearer[2] = {0, 0}, moved[2] = {0, 0}, within = 0, total = 0;
  for (int substeps : {12, 0}) {
    SafetyFilterOptions options;
    options.clearance = 0.03;
    options.substeps = substeps;
    SafetyFilter filter(ArmModel::ur5(), options);
    const bool checked = substeps > 0;
    // Steps up to 1.5 rad: some past the action limit.
    for_each_draw(rng, 500, 0.5, 1.5, [&](const EnvData& d, std::vector<float>& o, std::vector<std::int32_t>& len,
                                          TeamConfiguration& a) {
      const int n = static_cast<int>(a.rows());
      filter.filter(o.data(), len.data(), n, n, a.data());
      for (int i = 0; i < n; ++i) {
        // Arm i's step alone, as the env takes it.
        TeamConfiguration Q = d.q, target = d.q;
        for (int k = 0; k < kDof; ++k) target(i, k) += std::clamp(a(i, k), -1.0, 1.0);
        moved[checked] += (target.row(i) - Q.row(i)).cwiseAbs().maxCoeff() > 0;
        total += checked;
        std::vector<double> now(len[i], 0.0), least(len[i], std::numeric_limits<double>::infinity());
        std::vector<std::unique_ptr<CollisionChecker>> pairs(len[i]);
        for (int k = 0; k < len[i]; ++k) {
          const int j = d.neighbours[i * d.capacity + k];
          if (j == i) continue;
          pairs[k] = make_collision_checker(Team(ArmModel::ur5(), {d.task.base_poses[i], d.task.base_poses[j]}));
          TeamConfiguration pair(2, kDof);
          pair << Q.row(i), Q.row(j);
          now[k] = pairs[k]->arm_distance(pair);
          within += checked && now[k] < options.clearance;
        }
        const auto checker = make_collision_checker(Team(ArmModel::ur5(), d.task.base_poses));
        bool touches = false;
        for (int s = 0; s < control.config.substeps; ++s) {
          joint_substep(control, Q, target);
          std::vector<char> flags;
          checker->colliding_arms(Q, flags);
          touches = touches || flags[i] != 0;
          for (int k = 0; k < len[i]; ++k) {
            if (!pairs[k]) continue;
            const int j = d.neighbours[i * d.capacity + k];
            TeamConfiguration pair(2, kDof);
            pair << Q.row(i), Q.row(j);
            least[k] = std::min(least[k], pairs[k]->arm_distance(pair));
          }
        }
        touched[checked] += touches;
        for (int k = 0; k < len[i]; ++k) {
          if (pairs[k] && least[k] < std::min(options.clearance, now[k]) - 1e-4 - 1e-9) ++nearer[checked];
        }
      }
    });
  }
  EXPECT_EQ(touched[1], 0);
  EXPECT_EQ(nearer[1], 0);
  EXPECT_GT(within, 0) << "no draw put an arm within the clearance of a neighbour";
  EXPECT_GT(2 * moved[1], total);  // most filtered actions still move
  EXPECT_GT(touched[0] + nearer[0], 0) << "the end of the commanded step alone found every step free";
}

// With substep_spacing, the substeps checked are those that far apart and the last one: the
// step's end still touches no still neighbour and keeps the clearance (or, from a neighbour
// within it now, no less than now), most actions get the factor that checking every substep
// gives them, and a spacing wider than any step checks its end alone, which is not enough.
TEST(SafetyFilter, SpacedSubstepsStillCheckTheStepsEnd) {
  const EnvModel control;
  std::mt19937_64 rng(17);
  int end_touched = 0, end_nearer = 0, same = 0, actions = 0, differ_wide = 0;
  SafetyFilterOptions every, spaced, wide;
  every.clearance = spaced.clearance = wide.clearance = 0.03;
  every.substeps = spaced.substeps = wide.substeps = 12;
  spaced.substep_spacing = 0.05;
  wide.substep_spacing = 10.0;
  SafetyFilter all_filter(ArmModel::ur5(), every), spaced_filter(ArmModel::ur5(), spaced),
      wide_filter(ArmModel::ur5(), wide);
  for_each_draw(rng, 900, 0.3, 1.0, [&](const EnvData& d, std::vector<float>& o, std::vector<std::int32_t>& len,
                                        TeamConfiguration& a) {
    const int n = static_cast<int>(a.rows());
    const auto checker = make_collision_checker(Team(ArmModel::ur5(), d.task.base_poses));
    TeamConfiguration b = a, c = a;
    std::vector<double> fa(n), fb(n), fc(n);
    all_filter.filter(o.data(), len.data(), n, n, a.data(), fa.data());
    spaced_filter.filter(o.data(), len.data(), n, n, b.data(), fb.data());
    wide_filter.filter(o.data(), len.data(), n, n, c.data(), fc.data());
    for (int i = 0; i < n; ++i) {
      ++actions;
      same += fa[i] == fb[i];
      differ_wide += fa[i] != fc[i];
      // Arm i's spaced step alone, as the env takes it, to its end.
      TeamConfiguration Q = d.q, target = d.q;
      for (int k = 0; k < kDof; ++k) target(i, k) += std::clamp(b(i, k), -1.0, 1.0);
      TeamConfiguration start = Q;
      for (int s = 0; s < control.config.substeps; ++s) joint_substep(control, Q, target);
      std::vector<char> flags;
      checker->colliding_arms(Q, flags);
      end_touched += flags[i] != 0;
      for (int k = 0; k < len[i]; ++k) {
        const int j = d.neighbours[i * d.capacity + k];
        if (j == i) continue;
        const auto pair_checker = make_collision_checker(Team(ArmModel::ur5(), {d.task.base_poses[i], d.task.base_poses[j]}));
        TeamConfiguration before(2, kDof), after(2, kDof);
        before << start.row(i), start.row(j);
        after << Q.row(i), Q.row(j);
        const double now = pair_checker->arm_distance(before);
        end_nearer += pair_checker->arm_distance(after) < std::min(spaced.clearance, now) - 1e-4 - 1e-9;
      }
    }
  });
  EXPECT_EQ(end_touched, 0);
  EXPECT_EQ(end_nearer, 0);
  EXPECT_GT(10 * same, 9 * actions) << same << " of " << actions;
  EXPECT_GT(differ_wide, 0) << "checking the step's end alone gave every action the factor of every substep";
}

// With a motion margin of 1, two arms outside each other's clearance that both take their
// filtered actions at once (the env's step, both moving) keep the clearance at every substep:
// each kept the clearance plus its own motion from where the other was. Without the margin,
// some such steps bring them within it.
TEST(SafetyFilter, AMotionMarginKeepsTwoMovingArmsApart) {
  const EnvModel control;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int within[2] = {0, 0}, pairs = 0;
  for (double margin : {1.0, 0.0}) {
    SafetyFilterOptions options;
    options.clearance = 0.03;
    options.substeps = 12;
    options.motion_margin = margin;
    SafetyFilter filter(ArmModel::ur5(), options);
    std::mt19937_64 draws(rng);  // the same draws for both margins
    // Two facing arms 0.7 m apart, drawn about home until they are near each other (within
    // 12 cm) but outside the clearance.
    const std::vector<Pose> bases{armada::test::base_at(0, 0), armada::test::base_at(0.7, 0, M_PI)};
    const auto checker = make_collision_checker(Team(ArmModel::ur5(), bases));
    for (int t = 0; t < 60; ++t) {
      TeamConfiguration start(2, kDof);
      double gap = 0;
      do {
        for (int i = 0; i < 2; ++i)
          for (int k = 0; k < kDof; ++k) start(i, k) = ArmModel::ur5().home()[k] + 1.2 * u(draws);
        gap = checker->in_collision(start) ? 0.0 : checker->arm_distance(start);
      } while (!(gap >= options.clearance && gap < 0.12));
      MultiArmEnv env;
      env.reset(armada::test::make_task(bases, start, start));
      const EnvData& d = env.data();
      std::vector<float> o;
      std::vector<std::int32_t> len;
      env.observe(o, len);
      for (int trial = 0; trial < 6; ++trial) {
        TeamConfiguration a(2, kDof);
        for (int i = 0; i < 2; ++i)
          for (int k = 0; k < kDof; ++k) a(i, k) = u(draws) * (trial % 2 ? 1.0 : 0.4);
        filter.filter(o.data(), len.data(), 2, 2, a.data());
        TeamConfiguration Q = d.q, target = d.q + a.cwiseMax(-1.0).cwiseMin(1.0);
        double least = std::numeric_limits<double>::infinity();
        for (int s = 0; s < control.config.substeps; ++s) {
          joint_substep(control, Q, target);
          least = std::min(least, checker->arm_distance(Q));
        }
        within[margin > 0] += least < options.clearance - 1e-9;
        pairs += margin > 0;
      }
    }
  }
  EXPECT_EQ(pairs, 360);
  EXPECT_EQ(within[1], 0);
  EXPECT_GT(within[0], 0) << "no draw brought two moving arms within the clearance without the margin";
}

TEST(SafetyFilter, EmptySlotsAndBadInputs) {
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{-0.1, {1.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {0.5, 1.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0, 0.0}, "native"}), std::invalid_argument);
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0}, "no-such-backend"}),
               std::invalid_argument);
  for (double reach : {0.0, -0.5, 1.5, std::nan("")}) {
    EXPECT_THROW(SafetyFilter(ArmModel::ur5(), SafetyFilterOptions{0.01, {1.0}, "native", reach}), std::invalid_argument)
        << reach;
  }
  expect_refused(&SafetyFilterOptions::lead, {-1.0, std::nan("")});
  expect_refused(&SafetyFilterOptions::resolution, {-1.0, std::nan("")});
  expect_refused(&SafetyFilterOptions::kp, {0.0, 1.5, std::nan("")});
  expect_refused(&SafetyFilterOptions::substep_dt, {0.0, -1.0, std::nan("")});
  expect_refused(&SafetyFilterOptions::action_limit, {0.0, -1.0, std::nan("")});
  expect_refused(&SafetyFilterOptions::motion_margin, {-0.5, std::nan("")});
  expect_refused(&SafetyFilterOptions::substep_spacing, {-0.05, std::nan(""), std::numeric_limits<double>::infinity()});
  SafetyFilterOptions negative_substeps;
  negative_substeps.substeps = -1;
  EXPECT_THROW(SafetyFilter(ArmModel::ur5(), negative_substeps), std::invalid_argument);
  SafetyFilter filter(ArmModel::ur5(), SafetyFilterOptions{});
  std::vector<float> o(2 * 107, 0.0f);
  std::vector<std::int32_t> len{0, 0};
  std::vector<double> a(12, 0.3), applied(2, -1.0);
  filter.filter(o.data(), len.data(), 2, 1, a.data(), applied.data());
  for (double x : a) EXPECT_EQ(x, 0.3);
  EXPECT_EQ(applied[0], 1.0);
  // A base pose whose quaternion is zero is not a pose: it throws before any action changes.
  std::vector<std::int32_t> one{1, 1};
  EXPECT_THROW(filter.filter(o.data(), one.data(), 2, 1, a.data(), applied.data()), std::invalid_argument);
  for (double x : a) EXPECT_EQ(x, 0.3);
}

// Yielding: arm 0 sits at its target beside arm 1, which is stopped far from its own target.
// Arm 0 (nearer its target) makes way, stepping up the gradient of their separation; arm 1 does
// not yield to an arm that has arrived, and nothing yields with yield_step 0, to a moving
// neighbour, or beyond yield_distance.
TEST(SafetyFilter, AnArmAtItsTargetMakesWayForAStuckNeighbour) {
  using armada::test::base_at;
  using armada::test::make_task;
  const std::vector<Pose> bases{base_at(0, 0), base_at(0.7, 0)};
  const Team team(ArmModel::ur5(), bases);
  auto contact = make_collision_checker(team);
  auto alone0 = make_collision_checker(Team(ArmModel::ur5(), {bases[0]}));
  auto alone1 = make_collision_checker(Team(ArmModel::ur5(), {bases[1]}));
  // The arms' separation from each other; the start also has an arm nearer to itself or the
  // ground than to the other arm, so that the two-arm team's smallest separation is not theirs.
  const auto own = [&](const TeamConfiguration& Q) {
    return std::min(alone0->min_distance(Q.topRows(1)), alone1->min_distance(Q.bottomRows(1)));
  };
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  TeamConfiguration start(2, kDof);
  double gap = -1;
  const auto wanted = [&] { return gap > 0.005 && gap < 0.04 && own(start) > 0 && own(start) < gap; };
  for (int t = 0; t < 200000 && !wanted(); ++t) {
    for (int i = 0; i < 2; ++i)
      for (int k = 0; k < kDof; ++k) start(i, k) = u(rng);
    gap = contact->arm_distance(start);
  }
  ASSERT_TRUE(wanted()) << "no start with the arms 0.5-4 cm apart and an arm nearer to itself or the ground";
  EXPECT_LT(contact->min_distance(start), gap);
  TeamConfiguration goal = start;
  goal(1, 0) += 1.5;  // arm 1's target: far from where it is
  MultiArmEnv env;
  env.reset(make_task(bases, start, goal));
  std::vector<float> o;
  std::vector<std::int32_t> len;
  env.observe(o, len);
  ASSERT_EQ(len[0], 2);
  SafetyFilterOptions options;
  options.yield_step = 0.5;
  SafetyFilter filter(ArmModel::ur5(), options);
  TeamConfiguration a = TeamConfiguration::Zero(2, kDof);
  std::vector<double> applied(2);
  filter.filter(o.data(), len.data(), 2, 2, a.data(), applied.data());
  EXPECT_EQ(filter.yields(), 1);
  EXPECT_EQ(a.row(1).cwiseAbs().maxCoeff(), 0.0);  // arm 1 waits on an arm that has arrived: no yield
  const double widest = a.row(0).cwiseAbs().maxCoeff();
  EXPECT_GT(applied[0], 0.0);
  EXPECT_NEAR(widest, applied[0] * options.yield_step, 1e-12);
  // The step opens the gap.
  TeamConfiguration moved = start;
  moved.row(0) += 0.2 * a.row(0) / widest;
  EXPECT_GT(contact->arm_distance(moved), gap);
  // No yield when off, when the neighbour moves, or beyond yield_distance.
  SafetyFilter off(ArmModel::ur5(), SafetyFilterOptions{});
  TeamConfiguration b = TeamConfiguration::Zero(2, kDof);
  off.filter(o.data(), len.data(), 2, 2, b.data(), applied.data());
  EXPECT_EQ(b.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(off.yields(), 0);
  std::vector<float> moving = o;
  moving[obs::kJointsPrev] += 0.01f;  // arm 0's sequence: element 0 is arm 1, which now moved
  b.setZero();
  filter.filter(moving.data(), len.data(), 1, 2, b.data(), applied.data());
  EXPECT_EQ(b.row(0).cwiseAbs().maxCoeff(), 0.0);
  SafetyFilterOptions any = options;  // ... unless every neighbour short of its target counts
  any.yield_stopped = std::numeric_limits<double>::infinity();
  SafetyFilter to_moving(ArmModel::ur5(), any);
  b.setZero();
  to_moving.filter(moving.data(), len.data(), 1, 2, b.data(), applied.data());
  EXPECT_EQ(to_moving.yields(), 1);
  EXPECT_GT(b.row(0).cwiseAbs().maxCoeff(), 0.0);
  // ... or unless a neighbour that moves without coming nearer its target counts (yield_progress):
  // arm 1's end effector is where it was at t-1, so it made no progress; once it came 1 cm nearer,
  // it has made more than 1 mm and is not yielded to.
  SafetyFilterOptions slow = options;
  slow.yield_progress = 0.001;
  SafetyFilter to_slow(ArmModel::ur5(), slow);
  b.setZero();
  to_slow.filter(moving.data(), len.data(), 1, 2, b.data(), applied.data());
  EXPECT_EQ(to_slow.yields(), 1);
  EXPECT_GT(b.row(0).cwiseAbs().maxCoeff(), 0.0);
  std::vector<float> progressing = moving;
  {
    float* el = progressing.data();  // element 0 of arm 0's sequence: arm 1
    double error = 0;
    for (int k = 0; k < 3; ++k) error += std::pow(el[obs::kEndEffector + k] - el[obs::kTarget + k], 2);
    error = std::sqrt(error);
    ASSERT_GT(error, 0.05);
    for (int k = 0; k < 3; ++k) {
      const double away = (el[obs::kEndEffector + k] - el[obs::kTarget + k]) / error;
      el[obs::kEndEffectorPrev + k] = static_cast<float>(el[obs::kEndEffector + k] + 0.01 * away);
      el[obs::kTargetPrev + k] = el[obs::kTarget + k];
    }
  }
  b.setZero();
  to_slow.filter(progressing.data(), len.data(), 1, 2, b.data(), applied.data());
  EXPECT_EQ(to_slow.yields(), 1);  // unchanged
  EXPECT_EQ(b.row(0).cwiseAbs().maxCoeff(), 0.0);
  SafetyFilterOptions near = options;
  near.yield_distance = 0.5 * gap;
  SafetyFilter short_reach(ArmModel::ur5(), near);
  b.setZero();
  short_reach.filter(o.data(), len.data(), 2, 2, b.data(), applied.data());
  EXPECT_EQ(short_reach.yields(), 0);
  expect_refused(&SafetyFilterOptions::yield_step, {-0.1, std::nan("")});
  expect_refused(&SafetyFilterOptions::yield_distance, {0.0, -0.1, std::nan("")});
  expect_refused(&SafetyFilterOptions::yield_tolerance, {0.0, -0.1, std::nan("")});
  expect_refused(&SafetyFilterOptions::yield_stopped, {0.0, -0.1, std::nan("")});
  expect_refused(&SafetyFilterOptions::yield_progress, {-0.001, std::nan(""), std::numeric_limits<double>::infinity()});
}

// Sliding: an arm whose action heads straight into its neighbour is stopped by every factor; with
// slide on it instead takes that action without the part toward the neighbour, pushed away, and
// the filter passes it. The search finds a start where the first holds; the arm is farther from
// its target than its neighbour (which has arrived and so yields to it), so it does not yield.
TEST(SafetyFilter, ABlockedArmSlidesRoundItsNeighbour) {
  using armada::test::base_at;
  using armada::test::make_task;
  const std::vector<Pose> bases{base_at(0, 0), base_at(0.7, 0)};
  auto contact = make_collision_checker(Team(ArmModel::ur5(), bases));
  for (int substeps : {0, 12}) {  // the way alone, and with the env step's substeps
    SCOPED_TRACE("substeps " + std::to_string(substeps));
    SafetyFilterOptions plain_options;
    plain_options.resolution = 0.05;
    plain_options.yield_step = 1.0;
    plain_options.substeps = substeps;
    SafetyFilterOptions slide_options = plain_options;
    slide_options.slide = 0.5;
    SafetyFilter plain(ArmModel::ur5(), plain_options), sliding(ArmModel::ur5(), slide_options);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    bool found = false;
    for (int t = 0; t < 200000 && !found; ++t) {
      TeamConfiguration start(2, kDof);
      for (int i = 0; i < 2; ++i)
        for (int k = 0; k < kDof; ++k) start(i, k) = u(rng);
      const double gap = contact->arm_distance(start);
      if (!(gap > 0.003 && gap < 0.03) || contact->in_collision(start)) continue;
      JointVector g;  // the separation's gradient in arm 0's joints
      for (int k = 0; k < kDof; ++k) {
        TeamConfiguration moved = start;
        moved(0, k) += 0.02;
        g[k] = (contact->arm_distance(moved) - gap) / 0.02;
      }
      if (!(g.cwiseAbs().maxCoeff() > 1e-6)) continue;
      TeamConfiguration goal = start;
      goal(0, 0) += 1.5;  // arm 0 is far from its target; arm 1 is at its own
      MultiArmEnv env;
      env.reset(make_task(bases, start, goal));
      std::vector<float> o;
      std::vector<std::int32_t> len;
      env.observe(o, len);
      TeamConfiguration toward = TeamConfiguration::Zero(2, kDof);
      toward.row(0) = (-0.4 / g.cwiseAbs().maxCoeff()) * g.transpose();
      TeamConfiguration a = toward, b = toward;
      std::vector<double> applied_plain(2), applied_slide(2);
      plain.filter(o.data(), len.data(), 2, 2, a.data(), applied_plain.data());
      if (applied_plain[0] != 0.0) continue;
      const long long before = sliding.slides();
      sliding.filter(o.data(), len.data(), 2, 2, b.data(), applied_slide.data());
      EXPECT_EQ(plain.slides(), 0);
      EXPECT_EQ(a.row(0).cwiseAbs().maxCoeff(), 0.0);
      if (applied_slide[0] == 0.0) {
        EXPECT_EQ(sliding.slides(), before);  // tried and failed: the arm holds still
        EXPECT_EQ(b.row(0).cwiseAbs().maxCoeff(), 0.0);
        continue;
      }
      found = true;
      EXPECT_EQ(sliding.slides(), before + 1);
      // The slid action no longer approaches the neighbour, and its end is free.
      EXPECT_GT(b.row(0).dot(g.transpose()), 0.0);
      TeamConfiguration end = start;
      end.row(0) += b.row(0);
      EXPECT_FALSE(contact->in_collision(end));
    }
    ASSERT_TRUE(found) << "no start where the action is blocked and its sliding version passes";
  }
  expect_refused(&SafetyFilterOptions::slide, {-0.1, std::nan(""), std::numeric_limits<double>::infinity()});
}

// Sliding off the arm itself: one arm alone whose action folds it into itself (or the ground) is
// stopped by every factor; with slide on it takes an action that passes instead, its end free.
TEST(SafetyFilter, AnArmBlockedByItselfSlidesOff) {
  using armada::test::base_at;
  using armada::test::make_task;
  const std::vector<Pose> bases{base_at(0, 0)};
  auto alone = make_collision_checker(Team(ArmModel::ur5(), bases));
  SafetyFilterOptions plain_options;
  plain_options.resolution = 0.05;
  SafetyFilterOptions slide_options = plain_options;
  slide_options.slide = 0.5;
  SafetyFilter plain(ArmModel::ur5(), plain_options), sliding(ArmModel::ur5(), slide_options);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-3.0, 3.0), v(-1.0, 1.0);
  int blocked = 0, slid = 0;
  for (int t = 0; t < 20000 && slid < 3; ++t) {
    TeamConfiguration start(1, kDof);
    for (int k = 0; k < kDof; ++k) start(0, k) = u(rng);
    if (alone->in_collision(start)) continue;
    TeamConfiguration goal = start;
    goal(0, 0) += 1.0;
    MultiArmEnv env;
    env.reset(make_task(bases, start, goal));
    std::vector<float> o;
    std::vector<std::int32_t> len;
    env.observe(o, len);
    TeamConfiguration a(1, kDof);
    for (int k = 0; k < kDof; ++k) a(0, k) = v(rng);
    TeamConfiguration b = a;
    std::vector<double> applied(1);
    plain.filter(o.data(), len.data(), 1, 1, a.data(), applied.data());
    if (applied[0] != 0.0) continue;
    ++blocked;
    const long long before = sliding.slides();
    sliding.filter(o.data(), len.data(), 1, 1, b.data(), applied.data());
    if (applied[0] == 0.0) {
      EXPECT_EQ(sliding.slides(), before);
      EXPECT_EQ(b.cwiseAbs().maxCoeff(), 0.0);
      continue;
    }
    ++slid;
    EXPECT_EQ(sliding.slides(), before + 1);
    EXPECT_FALSE(alone->in_collision(start + b));
  }
  EXPECT_EQ(plain.slides(), 0);
  ASSERT_EQ(slid, 3) << "of " << blocked << " blocked actions, " << slid << " slid";
}
