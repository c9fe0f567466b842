// The "ompl" planner backend: ompl::geometric::RRTConnect in a RealVectorStateSpace of the
// composite joints, with the project's native checker as state validity checker and as motion
// validator (the same bisection-order edge check at the same resolution as the native planner).
// Every query samples from a stream of its own, seeded from (options.seed, query number): OMPL
// seeds its generators from one process-wide seed in the order they are made, which would make
// a plan depend on the thread and on every planner made before it.
#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include <chrono>
#include <cstdint>
#include <mutex>

#include "armada/task/task_sampler.hpp"
#include "planning/birrt_backends.hpp"

namespace armada::detail {

namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

void copy_state(const ob::State* s, TeamConfiguration& Q) {
  const double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
  std::copy(v, v + Q.size(), Q.data());
}

// Shared by the validity checker and the motion validator of one planner (OMPL calls them
// from the planning thread only).
struct CheckerState {
  std::unique_ptr<CollisionChecker> checker;
  TeamConfiguration qa, qb;
  double resolution = 0.05;
};

class TeamMotionValidator : public ob::MotionValidator {
 public:
  TeamMotionValidator(const ob::SpaceInformationPtr& si, CheckerState* state) : ob::MotionValidator(si), s_(state) {}

  // OMPL grows trees from valid states, so the first end is not re-checked.
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    copy_state(a, s_->qa);
    copy_state(b, s_->qb);
    const bool free = !s_->checker->motion_in_collision(s_->qa, s_->qb, s_->resolution, false);
    free ? ++valid_ : ++invalid_;
    return free;
  }

  // Walks the edge from a and reports the last valid fraction (used by some OMPL planners).
  bool checkMotion(const ob::State* a, const ob::State* b, std::pair<ob::State*, double>& last_valid) const override {
    copy_state(a, s_->qa);
    copy_state(b, s_->qb);
    const double span = (s_->qb - s_->qa).cwiseAbs().maxCoeff();
    const int steps = std::max(1, static_cast<int>(std::ceil(span / s_->resolution)));
    TeamConfiguration q = s_->qa;
    for (int i = 1; i <= steps; ++i) {
      q = s_->qa + (s_->qb - s_->qa) * (static_cast<double>(i) / steps);
      if (s_->checker->in_collision(q)) {
        last_valid.second = static_cast<double>(i - 1) / steps;
        if (last_valid.first) si_->getStateSpace()->interpolate(a, b, last_valid.second, last_valid.first);
        ++invalid_;
        return false;
      }
    }
    ++valid_;
    return true;
  }

 private:
  CheckerState* s_;
};

// The uniform sampler of one query, on that query's random stream.
class SeededSampler final : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, std::uint_fast32_t seed) : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

class OmplBiRRT final : public BiRRT {
 public:
  OmplBiRRT(const Team& team, const BiRRTOptions& options) : BiRRT(options), team_(team) {
    static std::once_flag quiet;
    std::call_once(quiet, [] { ompl::msg::setLogLevel(ompl::msg::LOG_WARN); });
    state_.checker = make_clearance_checker(team_, options.clearance);
    state_.qa.resize(team_.size(), kDof);
    state_.qb.resize(team_.size(), kDof);
    state_.resolution = options_.resolution;
    const int dof = team_.dof();
    space_ = std::make_shared<ob::RealVectorStateSpace>(dof);
    ob::RealVectorBounds bounds(dof);
    for (int i = 0; i < team_.size(); ++i) {
      for (int k = 0; k < kDof; ++k) {
        bounds.setLow(i * kDof + k, team_.model().lower()[k]);
        bounds.setHigh(i * kDof + k, team_.model().upper()[k]);
      }
    }
    space_->setBounds(bounds);
    // RRTConnect makes its sampler in its first solve(): one planner per query, so one stream each.
    space_->setStateSamplerAllocator([this](const ob::StateSpace* space) -> ob::StateSamplerPtr {
      return std::make_shared<SeededSampler>(space, query_seed_);
    });
    si_ = std::make_shared<ob::SpaceInformation>(space_);
    CheckerState* s = &state_;
    si_->setStateValidityChecker([s](const ob::State* x) {
      copy_state(x, s->qa);
      return !s->checker->in_collision(s->qa);
    });
    si_->setMotionValidator(std::make_shared<TeamMotionValidator>(si_, s));
    si_->setup();
  }

  const char* backend() const override { return "ompl"; }
  CollisionChecker& checker() override { return *state_.checker; }

  PlanResult plan(const TeamConfiguration& start, const TeamConfiguration& goal, double time_limit) override {
    const auto t0 = std::chrono::steady_clock::now();
    check_query(team_, start, goal);
    query_seed_ = static_cast<std::uint_fast32_t>(task_seed(options_.seed, queries_++) & 0xffffffffu);
    CollisionChecker& checker = *state_.checker;
    const long long checks0 = checker.checks();
    const int dof = team_.dof();
    PlanResult r;
    auto finish = [&](const char* status) {
      r.status = status;
      r.collision_checks = checker.checks() - checks0;
      r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return r;
    };
    if (checker.in_collision(start)) return finish("invalid start");
    if (checker.in_collision(goal)) return finish("invalid goal");
    auto solved = [&](std::vector<double> path) {
      r.path = std::move(path);
      r.success = true;
      r.waypoints = static_cast<int>(r.path.size() / dof);
      r.raw_path_length = r.path_length = path_length(r.path, dof);
      if (options_.shortcut) {
        shortcut_path(checker, r.path, dof, options_.shortcut_iterations, options_.resolution, options_.seed + r.iterations);
        r.waypoints = static_cast<int>(r.path.size() / dof);
        r.path_length = path_length(r.path, dof);
      }
      return finish("solved");
    };
    std::vector<double> direct(start.data(), start.data() + dof);
    direct.insert(direct.end(), goal.data(), goal.data() + dof);
    if (options_.try_direct && !checker.motion_in_collision(start, goal, options_.resolution, false)) {
      return solved(std::move(direct));
    }

    ob::ScopedState<> s(space_), g(space_);
    for (int j = 0; j < dof; ++j) {
      s[j] = start.data()[j];
      g[j] = goal.data()[j];
    }
    auto pdef = std::make_shared<ob::ProblemDefinition>(si_);
    pdef->setStartAndGoalStates(s, g);
    auto planner = std::make_shared<og::RRTConnect>(si_);
    planner->setRange(options_.range);
    planner->setProblemDefinition(pdef);
    planner->setup();
    // RRTConnect checks the termination condition once per iteration (one sample each).
    int iterations = 0;
    bool timed_out = false;
    const int cap = options_.max_iterations;
    const ob::PlannerStatus status = planner->solve(ob::PlannerTerminationCondition([&] {
      if (time_limit > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > time_limit) {
        timed_out = true;
        return true;
      }
      return ++iterations > cap;
    }));
    r.iterations = std::min(iterations, cap);
    ob::PlannerData data(si_);
    planner->getPlannerData(data);
    r.tree_nodes = static_cast<int>(data.numVertices());
    if (status != ob::PlannerStatus::EXACT_SOLUTION) return finish(timed_out ? "time limit" : "iteration limit");
    const auto& path = *pdef->getSolutionPath()->as<og::PathGeometric>();
    std::vector<double> flat;
    flat.reserve(path.getStateCount() * dof);
    for (std::size_t k = 0; k < path.getStateCount(); ++k) {
      const double* v = path.getState(k)->as<ob::RealVectorStateSpace::StateType>()->values;
      flat.insert(flat.end(), v, v + dof);
    }
    // RRTConnect's path starts and ends at (copies of) the start and goal states themselves.
    std::copy(start.data(), start.data() + dof, flat.begin());
    std::copy(goal.data(), goal.data() + dof, flat.end() - dof);
    return solved(std::move(flat));
  }

 private:
  Team team_;
  CheckerState state_;
  std::shared_ptr<ob::RealVectorStateSpace> space_;
  ob::SpaceInformationPtr si_;
  std::uint64_t queries_ = 0;             // plan() calls so far
  std::uint_fast32_t query_seed_ = 0;     // the current query's sampler seed
};

}  // namespace

std::unique_ptr<BiRRT> make_ompl_birrt(const Team& team, const BiRRTOptions& options) {
  return std::make_unique<OmplBiRRT>(team, options);
}

}  // namespace armada::detail
