# Table 2, "No expert" (Ha, Xu, Song, CoRL 2020, section 5.1): the paper preset without BiRRT
# demonstrations. No task the policy fails is planned by the expert, so every transition in the
# replay buffer comes from the policy's own exploration. The paper: "the agent rarely
# experiences positive feedback while frequently collecting penalties due to collisions", and
# learns to stand still (0.001 / 0.000 / 0.000 / 0.000 at 1-4 arms).
base: paper
expert_on_failure: false
