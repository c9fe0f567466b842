# Table 2, "Individualistic" (section 5.1): the paper preset "trained from scratch without
# observations of other arms". Every arm's observation sequence holds the arm alone
# (observation_radius 0 m: no other base lies within it), in training and in its evaluations;
# evaluate its policy in the same env (configs/env/individualistic.yaml). Paper: 0.224 /
# 0.023 / 0.000 / 0.000.
base: paper
env_set:
  observation_radius: 0.0
