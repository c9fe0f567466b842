# curriculum-2cm.yaml with the team reward alone: no per-arm reach reward (an experiment of
# docs/results/training/sac.md).
#
# Under the default rewards an arm within tolerance earns 0.01 per substep (0.12 per action) for
# as long as the episode lasts, while the episode ends, with a one-time 1.0, at the first
# substep where every arm is within tolerance: with gamma 0.99, staying within tolerance while a
# teammate stays out is worth about 0.12 / (1 - 0.99) = 12 to an arm, finishing about 1. Here
# finishing is the only positive return. Measured: the fast preset's SAC run still lost its
# held-out success to time-outs at 4,000-6,000 updates, as the runs with the reach reward did,
# but unlike them it recovered (0.685-0.74 to 13,000 updates) with a bounded mean Q. It never
# beat the peak of the first 1,000 updates, so the presets keep the paper's rewards for now.

reach_reward: 0.0

curriculum:
  enabled: true
  graduation_success: 0.7
  window: 100
  levels:
    - [0.100, 0.20]
    - [0.080, 0.16]
    - [0.060, 0.14]
    - [0.040, 0.10]
    - [0.036, 0.09]
    - [0.032, 0.08]
    - [0.028, 0.07]
    - [0.026, 0.06]
    - [0.024, 0.05]
    - [0.022, 0.05]
    - [0.021, 0.05]
    - [0.020, 0.05]
