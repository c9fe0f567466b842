# The training env: default.yaml's numbers with the paper's tolerance curriculum
# (supplementary Table 4), from 10 cm / 0.2 rad down to 1 cm / 0.05 rad.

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
    - [0.019, 0.05]
    - [0.018, 0.05]
    - [0.017, 0.05]
    - [0.016, 0.05]
    - [0.015, 0.05]
    - [0.014, 0.05]
    - [0.013, 0.05]
    - [0.012, 0.05]
    - [0.011, 0.05]
    - [0.010, 0.05]
