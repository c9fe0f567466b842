// Constructors of the planner backends and checks shared by them (internal).
#pragma once

#include <memory>

#include "armada/planning/birrt.hpp"

namespace armada::detail {

/// The native RRT-Connect.
std::unique_ptr<BiRRT> make_native_birrt(const Team& team, const BiRRTOptions& options);
#ifdef ARMADA_WITH_OMPL
/// ompl::geometric::RRTConnect with the project's checker.
std::unique_ptr<BiRRT> make_ompl_birrt(const Team& team, const BiRRTOptions& options);
#endif

/// Throws std::invalid_argument unless start and goal are num_arms x 6, finite and within the
/// joint limits.
void check_query(const Team& team, const TeamConfiguration& start, const TeamConfiguration& goal);

}  // namespace armada::detail
