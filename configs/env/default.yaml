# The multi-arm environment of the paper (section 4.2; DESIGN section 3 "Environment step").
# Every key is optional; left-out keys keep these values (EnvConfig's defaults).

substeps: 12              # physics substeps per action (one action = 0.05 s)
substep_dt: 0.004166666666666667   # 1/240 s
kp: 0.02                  # q <- q + kp (target - q) per substep, then velocity and position clamps
action_limit: 1.0         # each joint step of an action is clipped to [-1, 1] rad
max_steps: 500            # actions before truncation
collision_penalty: -0.05  # per substep, to an arm in collision
reach_reward: 0.01        # per substep, to an arm within tolerance
team_reward: 1.0          # per substep, to every arm when all are within tolerance
position_tolerance: 0.02  # evaluation tolerances: 2 cm ...
orientation_tolerance: 0.1  # ... and 0.1 rad, 2 acos|<qa, qb>|
observation_radius: 1.7   # an arm observes arms whose bases are within 1.7 m
collision_backend: native # native (exact verdicts, the default) | capsules (capsule model only, conservative) | exact | fcl | bullet

curriculum:               # training only: reach tolerances tightened level by level
  enabled: false
  graduation_success: 0.7 # graduate when success over the window exceeds 70%
  window: 100             # the latest 100 episodes at the current level
  levels: []              # [position_m, orientation_rad], loosest first; see curriculum.yaml
