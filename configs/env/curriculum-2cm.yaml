# The paper's tolerance curriculum (supplementary Table 4, curriculum.yaml) stopped at the
# evaluation's 2 cm (orientation to 0.05 rad, as the paper), an experiment of
# docs/results/training/sac.md. The fast-mix run's held-out success at 2 cm / 0.1 rad fell from
# 0.745 to 0.52-0.60 as its curriculum went below 2 cm; stopping at 2 cm did not prevent that
# fall (it came at the same point, with the same time-outs), so the presets keep the paper's.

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
