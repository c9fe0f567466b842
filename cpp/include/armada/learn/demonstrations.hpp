// Expert demonstrations as transitions: executing a demonstration's actions through the env and
// storing every arm's (observation, action, reward, next observation, terminal) (part of the
// core: no libtorch).
#pragma once

#include <vector>

#include "armada/env/multi_arm_env.hpp"
#include "armada/learn/replay_buffer.hpp"

namespace armada {

/// Executes `actions` (steps x num_arms x 6) on `task` through the env and adds one transition
/// per arm and step to `buffer` (terminal when the episode terminated at that step). Returns the
/// step outcome that ended the execution (or the last one).
StepOutcome record_demonstration(const EnvModel& model, const Task& task, const std::vector<double>& actions,
                                 SequenceReplayBuffer& buffer);

}  // namespace armada
