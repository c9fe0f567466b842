// Options of the multi-arm environment (paper section 4.2, DESIGN section 3 "Environment step").
#pragma once

#include <string>
#include <vector>

namespace armada {

/// One level of the tolerance curriculum (paper supplementary Table 4).
struct CurriculumLevel {
  /// Reach tolerance on the end-effector position (m).
  double position_tolerance = 0.02;
  /// Reach tolerance on the end-effector orientation, 2 acos|<qa, qb>| (rad).
  double orientation_tolerance = 0.1;
};

/// Options of the curriculum that tightens the reach tolerances during training.
struct CurriculumConfig {
  /// Whether the batched env applies the curriculum (off: the fixed tolerances of EnvConfig).
  bool enabled = false;
  /// Levels from loosest to tightest; training starts at the first.
  std::vector<CurriculumLevel> levels;
  /// Graduate to the next level when the success rate over the window exceeds this.
  double graduation_success = 0.7;
  /// Number of most recent episodes (at the current level) the success rate is taken over.
  int window = 100;
};

/// Options of one multi-arm environment. The defaults are the paper's numbers and equal
/// configs/env/default.yaml (a test keeps the two in step).
struct EnvConfig {
  /// Physics substeps per action.
  int substeps = 12;
  /// Duration of one substep (s); an action lasts substeps * substep_dt.
  double substep_dt = 1.0 / 240.0;
  /// Proportional gain per substep: q <- q + kp (target - q), before the velocity clamp.
  double kp = 0.02;
  /// Each joint step of an action is clipped to [-action_limit, action_limit] rad.
  double action_limit = 1.0;
  /// Actions per episode before truncation.
  int max_steps = 500;
  /// Reward per substep to an arm in collision.
  double collision_penalty = -0.05;
  /// Reward per substep to an arm within tolerance of its target.
  double reach_reward = 0.01;
  /// Reward per substep to every arm when all arms are within tolerance.
  double team_reward = 1.0;
  /// Reach tolerance on position (m), used when the curriculum is off.
  double position_tolerance = 0.02;
  /// Reach tolerance on orientation (rad), used when the curriculum is off.
  double orientation_tolerance = 0.1;
  /// An arm observes the arms whose bases lie within this distance of its own (m); 0: itself alone
  /// (the individualistic ablation).
  double observation_radius = 1.7;
  /// Collision backend of every env: "native", "fcl" or "bullet".
  std::string collision_backend = "native";
  /// The tolerance curriculum (training only).
  CurriculumConfig curriculum;

  /// Loads a config from YAML text; keys left out keep their defaults. Throws
  /// std::invalid_argument for an unknown key, a wrong type or an out-of-range value.
  static EnvConfig from_yaml_string(const std::string& text);
  /// Loads a config from a YAML file (see from_yaml_string).
  static EnvConfig from_yaml_file(const std::string& path);
  /// The config as YAML text that from_yaml_string reads back to an equal config.
  std::string to_yaml() const;
  /// Throws std::invalid_argument naming the first field out of range.
  void validate() const;
};

}  // namespace armada
