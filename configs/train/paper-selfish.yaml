# Table 2, "Selfish" (section 5.1): the paper preset with a reward of individual agents, "+0.1
# whenever an arm individually reaches its target and -0.05 whenever it collides, without a
# special team reward when all arms reach their target poses". The env's reward per substep
# becomes: +0.1 for each arm within tolerance of its target, -0.05 for each arm in a collision,
# and no +1 for the team (the paper preset's team reward). Paper: 0.139 / 0.001 / 0.000 / 0.000.
base: paper
env_set:
  reach_reward: 0.1
  collision_penalty: -0.05
  team_reward: 0.0
