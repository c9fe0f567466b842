#include "armada/collision/team.hpp"

#include <stdexcept>

namespace armada {

Team::Team(const ArmModel& model, const std::vector<Pose>& base_poses)
    : model_(&model), poses_(base_poses) {
  if (base_poses.empty()) throw std::invalid_argument("expected a team of at least 1 arm, got 0");
  for (const auto& p : base_poses) bases_.push_back(pose_to_transform(p));
  const int n = size();
  interact_.assign(static_cast<size_t>(n) * n, 0);
  const double limit = 2.0 * model.reach();
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      interact_[i * n + j] = (i != j) && (bases_[i].t - bases_[j].t).norm() <= limit;
    }
  }
}

}  // namespace armada
