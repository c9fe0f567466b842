#include "armada/planning/birrt.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "planning/birrt_backends.hpp"

namespace armada {

namespace detail {

void check_query(const Team& team, const TeamConfiguration& start, const TeamConfiguration& goal) {
  const std::string n = std::to_string(team.size());
  for (const auto* q : {&start, &goal}) {
    const char* name = q == &start ? "start" : "goal";
    if (q->rows() != team.size()) {
      throw std::invalid_argument(std::string("birrt: expected ") + name + " of " + n + " x 6, got " +
                                  std::to_string(q->rows()) + " rows");
    }
    for (int i = 0; i < team.size(); ++i) {
      if (!team.model().within_limits(q->row(i).transpose())) {
        throw std::invalid_argument(std::string("birrt: expected the ") + name + " of arm " + std::to_string(i) +
                                    " to be finite and within the joint limits");
      }
    }
  }
}

namespace {

// BiRRTOptions::attempts > 1: the shortest solved path of several searches of one planner.
class ShortestOfBiRRT final : public BiRRT {
 public:
  ShortestOfBiRRT(const BiRRTOptions& options, std::unique_ptr<BiRRT> inner)
      : BiRRT(options), inner_(std::move(inner)) {}
  const char* backend() const override { return inner_->backend(); }
  CollisionChecker& checker() override { return inner_->checker(); }
  PlanResult plan(const TeamConfiguration& start, const TeamConfiguration& goal, double time_limit) override {
    PlanResult best = inner_->plan(start, goal, time_limit);
    long long checks = best.collision_checks;
    double seconds = best.seconds;
    int iterations = best.iterations;
    for (int k = 1; k < options_.attempts; ++k) {
      if (best.success && best.waypoints <= 2) break;                      // the direct edge
      if (!best.success && best.status.rfind("invalid", 0) == 0) break;  // no search can help
      PlanResult other = inner_->plan(start, goal, time_limit);
      checks += other.collision_checks, seconds += other.seconds, iterations += other.iterations;
      if (other.success && (!best.success || score(other, start, goal) < score(best, start, goal))) {
        best = std::move(other);
      }
    }
    best.collision_checks = checks, best.seconds = seconds, best.iterations = iterations;
    return best;
  }

 private:
  // The ranking of BiRRTOptions::arm_priority (the composite length without it).
  double score(const PlanResult& r, const TeamConfiguration& start, const TeamConfiguration& goal) const {
    if (!(options_.arm_priority > 0)) return r.path_length;
    const int n = static_cast<int>(start.rows());
    std::vector<double> move(n);
    for (int i = 0; i < n; ++i) move[i] = (goal.row(i) - start.row(i)).norm();
    double total = 0;
    const size_t dof = static_cast<size_t>(n) * kDof;
    for (int i = 0; i < n; ++i) {
      int below = 0;
      for (int j = 0; j < n; ++j) below += move[j] < move[i];
      const double rank = n > 1 ? static_cast<double>(below) / (n - 1) : 0.0;
      double length = 0;
      for (int k = 1; k < r.waypoints; ++k) {
        double d2 = 0;
        for (int m = 0; m < kDof; ++m) {
          const double t = r.path[k * dof + i * kDof + m] - r.path[(k - 1) * dof + i * kDof + m];
          d2 += t * t;
        }
        length += std::sqrt(d2);
      }
      total += (1.0 + options_.arm_priority * rank) * length;
    }
    return total;
  }
  std::unique_ptr<BiRRT> inner_;
};

}  // namespace

}  // namespace detail

std::vector<std::string> available_planner_backends() {
  std::vector<std::string> names{"native"};
#ifdef ARMADA_WITH_OMPL
  names.emplace_back("ompl");
#endif
  return names;
}

std::unique_ptr<BiRRT> make_birrt(const Team& team, const BiRRTOptions& options, const std::string& backend) {
  BiRRTOptions o = options;
  if (o.max_iterations < 1) throw std::invalid_argument("birrt: expected max_iterations >= 1");
  if (!(o.resolution > 0)) throw std::invalid_argument("birrt: expected a positive resolution");
  if (!(o.range >= 0) || !std::isfinite(o.range)) throw std::invalid_argument("birrt: expected range >= 0");
  if (!(o.clearance >= 0) || !std::isfinite(o.clearance)) throw std::invalid_argument("birrt: expected clearance >= 0 m");
  if (o.shortcut_iterations < 0) throw std::invalid_argument("birrt: expected shortcut_iterations >= 0");
  if (o.attempts < 1) throw std::invalid_argument("birrt: expected attempts >= 1, got " + std::to_string(o.attempts));
  if (!(o.arm_priority >= 0) || !std::isfinite(o.arm_priority)) {
    throw std::invalid_argument("birrt: expected a finite arm_priority >= 0");
  }

  if (o.range == 0) {
    // OMPL's default: a fifth of the joint-limit box's diagonal.
    double d2 = 0;
    for (int k = 0; k < kDof; ++k) {
      const double w = team.model().upper()[k] - team.model().lower()[k];
      d2 += w * w;
    }
    o.range = 0.2 * std::sqrt(d2 * team.size());
  }
  if (o.attempts > 1) {
    BiRRTOptions one = o;
    one.attempts = 1;
    return std::make_unique<detail::ShortestOfBiRRT>(o, make_birrt(team, one, backend));
  }
  if (backend == "native") return detail::make_native_birrt(team, o);
#ifdef ARMADA_WITH_OMPL
  if (backend == "ompl") return detail::make_ompl_birrt(team, o);
#endif
  std::string names;
  for (const auto& b : available_planner_backends()) names += (names.empty() ? "" : ", ") + b;
  throw std::invalid_argument("unknown planner backend '" + backend + "': expected one of " + names);
}

double path_length(const std::vector<double>& path, int dof) {
  double length = 0;
  const size_t n = path.size() / dof;
  for (size_t k = 1; k < n; ++k) {
    double d2 = 0;
    for (int j = 0; j < dof; ++j) {
      const double t = path[k * dof + j] - path[(k - 1) * dof + j];
      d2 += t * t;
    }
    length += std::sqrt(d2);
  }
  return length;
}

void shortcut_path(CollisionChecker& checker, std::vector<double>& path, int dof, int iterations, double resolution,
                   std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const int arms = dof / kDof;
  TeamConfiguration qa(arms, kDof), qb(arms, kDof);
  for (int it = 0; it < iterations; ++it) {
    const int n = static_cast<int>(path.size() / dof);
    if (n < 3) return;
    int i = std::uniform_int_distribution<int>(0, n - 1)(rng);
    int j = std::uniform_int_distribution<int>(0, n - 1)(rng);
    if (i > j) std::swap(i, j);
    if (j - i < 2) continue;
    std::copy(path.begin() + static_cast<long>(i) * dof, path.begin() + static_cast<long>(i + 1) * dof, qa.data());
    std::copy(path.begin() + static_cast<long>(j) * dof, path.begin() + static_cast<long>(j + 1) * dof, qb.data());
    if (!checker.motion_in_collision(qa, qb, resolution, false)) {
      path.erase(path.begin() + static_cast<long>(i + 1) * dof, path.begin() + static_cast<long>(j) * dof);
    }
  }
}

}  // namespace armada
