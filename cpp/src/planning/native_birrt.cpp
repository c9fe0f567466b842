// The native RRT-Connect: two trees in flat preallocated arrays, brute-force nearest neighbours
// (contiguous squared distances, which the compiler vectorises), edges checked by the native
// checker in bisection order.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "armada/planning/birrt.hpp"
#include "planning/birrt_backends.hpp"

namespace armada::detail {

namespace {

// One tree: node k's configuration at q[k * dof], its parent at parent[k] (-1 for the root).
struct Tree {
  std::vector<double> q;
  std::vector<int> parent;
  int size = 0;
  int dof = 0;

  void init(int d, int capacity) {
    dof = d;
    q.resize(static_cast<size_t>(capacity) * d);
    parent.resize(capacity);
    size = 0;
  }
  const double* node(int k) const { return q.data() + static_cast<size_t>(k) * dof; }
  int add(const double* x, int parent_index) {
    if (size == static_cast<int>(parent.size())) {  // rare: grow (the only allocation of a query)
      q.resize(q.size() * 2);
      parent.resize(parent.size() * 2);
    }
    std::copy(x, x + dof, q.data() + static_cast<size_t>(size) * dof);
    parent[size] = parent_index;
    return size++;
  }
  int nearest(const double* x) const {
    int best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (int k = 0; k < size; ++k) {
      const double* p = node(k);
      double d = 0;
      for (int j = 0; j < dof; ++j) {
        const double t = p[j] - x[j];
        d += t * t;
      }
      if (d < best_d) {
        best_d = d;
        best = k;
      }
    }
    return best;
  }
};

enum class Grow { kTrapped, kAdvanced, kReached };

class NativeBiRRT final : public BiRRT {
 public:
  NativeBiRRT(const Team& team, const BiRRTOptions& options)
      : BiRRT(options), team_(team), checker_(make_clearance_checker(team_, options.clearance)), dof_(team.dof()),
        rng_(options.seed) {
    const ArmModel& m = team_.model();
    lower_.resize(dof_);
    upper_.resize(dof_);
    for (int i = 0; i < team_.size(); ++i) {
      for (int k = 0; k < kDof; ++k) {
        lower_[i * kDof + k] = m.lower()[k];
        upper_[i * kDof + k] = m.upper()[k];
      }
    }
    // Trees start small (most queries end early) and double when full.
    const int capacity = 256;
    trees_[0].init(dof_, capacity);
    trees_[1].init(dof_, capacity);
    sample_.resize(dof_);
    step_.resize(dof_);
    qa_.resize(team_.size(), kDof);
    qb_.resize(team_.size(), kDof);
  }

  const char* backend() const override { return "native"; }
  CollisionChecker& checker() override { return *checker_; }

  PlanResult plan(const TeamConfiguration& start, const TeamConfiguration& goal, double time_limit) override {
    const auto t0 = std::chrono::steady_clock::now();
    const long long checks0 = checker_->checks();
    PlanResult r;
    check_query(team_, start, goal);
    auto finish = [&](const char* status) {
      r.status = status;
      r.collision_checks = checker_->checks() - checks0;
      r.tree_nodes = trees_[0].size + trees_[1].size;
      r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return r;
    };
    trees_[0].size = trees_[1].size = 0;
    if (checker_->in_collision(start)) return finish("invalid start");
    if (checker_->in_collision(goal)) return finish("invalid goal");
    trees_[0].add(start.data(), -1);
    trees_[1].add(goal.data(), -1);

    auto solved = [&](int a_node, int b_node, bool a_is_start) {
      const int s_node = a_is_start ? a_node : b_node, g_node = a_is_start ? b_node : a_node;
      extract_path(s_node, g_node, r);
      r.success = true;
      r.raw_path_length = r.path_length = path_length(r.path, dof_);
      if (options_.shortcut) {
        shortcut_path(*checker_, r.path, dof_, options_.shortcut_iterations, options_.resolution, rng_());
        r.waypoints = static_cast<int>(r.path.size() / dof_);
        r.path_length = path_length(r.path, dof_);
      }
      return finish("solved");
    };

    if (options_.try_direct && motion_free(start.data(), goal.data())) return solved(0, 0, true);

    const double range = options_.range;
    int a = 0;  // the tree extended toward the sample this iteration
    for (r.iterations = 0; r.iterations < options_.max_iterations;) {
      if (time_limit > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > time_limit) {
        return finish("time limit");
      }
      ++r.iterations;
      for (int j = 0; j < dof_; ++j) sample_[j] = std::uniform_real_distribution<double>(lower_[j], upper_[j])(rng_);
      Tree& ta = trees_[a];
      Tree& tb = trees_[1 - a];
      int added = -1;
      if (grow(ta, ta.nearest(sample_.data()), sample_.data(), range, added) != Grow::kTrapped) {
        // Connect: grow the other tree toward the new node until it gets there or is stopped.
        const double* target = ta.node(added);
        int from = tb.nearest(target);
        Grow g = Grow::kAdvanced;
        int b_added = -1;
        while (g == Grow::kAdvanced) {
          g = grow(tb, from, target, range, b_added);
          from = b_added;
        }
        if (g == Grow::kReached) return solved(added, b_added, a == 0);
      }
      a = 1 - a;
    }
    return finish("iteration limit");
  }

 private:
  // Extends tree t from node `from` toward x by at most `range`; the new node's index goes to
  // `added`. kReached when the new node is x itself.
  Grow grow(Tree& t, int from, const double* x, double range, int& added) {
    const double* p = t.node(from);
    double d2 = 0;
    for (int j = 0; j < dof_; ++j) d2 += (x[j] - p[j]) * (x[j] - p[j]);
    const double d = std::sqrt(d2);
    const bool reach = d <= range;
    if (reach) {
      std::copy(x, x + dof_, step_.data());
    } else {
      const double s = range / d;
      for (int j = 0; j < dof_; ++j) step_[j] = p[j] + s * (x[j] - p[j]);
    }
    if (!motion_free(p, step_.data())) return Grow::kTrapped;
    added = t.add(step_.data(), from);
    return reach ? Grow::kReached : Grow::kAdvanced;
  }

  // The edge a -> b, with a a known-valid tree node.
  bool motion_free(const double* a, const double* b) {
    std::copy(a, a + dof_, qa_.data());
    std::copy(b, b + dof_, qb_.data());
    return !checker_->motion_in_collision(qa_, qb_, options_.resolution, false);
  }

  // Start tree root -> s_node, then g_node -> goal tree root (s_node and g_node hold the same
  // configuration unless both are roots of a direct edge).
  void extract_path(int s_node, int g_node, PlanResult& r) {
    r.path.clear();
    chain_.clear();
    for (int k = s_node; k >= 0; k = trees_[0].parent[k]) chain_.push_back(k);
    for (auto it = chain_.rbegin(); it != chain_.rend(); ++it) {
      const double* p = trees_[0].node(*it);
      r.path.insert(r.path.end(), p, p + dof_);
    }
    const bool duplicate = std::equal(trees_[0].node(s_node), trees_[0].node(s_node) + dof_, trees_[1].node(g_node));
    for (int k = duplicate ? trees_[1].parent[g_node] : g_node; k >= 0; k = trees_[1].parent[k]) {
      const double* p = trees_[1].node(k);
      r.path.insert(r.path.end(), p, p + dof_);
    }
    r.waypoints = static_cast<int>(r.path.size() / dof_);
  }

  Team team_;
  std::unique_ptr<CollisionChecker> checker_;
  int dof_;
  std::mt19937_64 rng_;
  std::vector<double> lower_, upper_, sample_, step_;
  std::vector<int> chain_;
  Tree trees_[2];
  TeamConfiguration qa_, qb_;
};

}  // namespace

std::unique_ptr<BiRRT> make_native_birrt(const Team& team, const BiRRTOptions& options) {
  return std::make_unique<NativeBiRRT>(team, options);
}

}  // namespace armada::detail
