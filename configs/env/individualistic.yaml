# default.yaml's numbers, with every arm observing itself alone (observation_radius 0 m: no
# other base lies within it): the env of Table 2's "Individualistic" policy
# (configs/train/paper-individualistic.yaml), for its evaluations.

observation_radius: 0.0
