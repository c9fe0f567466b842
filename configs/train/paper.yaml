# The paper's training (Ha, Xu, Song, CoRL 2020, supplementary Table 3): SAC with fixed
# temperature, an unsquashed Gaussian, expert demonstrations stored for the tasks the policy
# failed, the tolerance curriculum (configs/env/curriculum.yaml) and the team reward.
# The original ran about 190k updates on 16 cores and a GPU; on 2 CPU cores one update takes
# seconds (bench/results/sac.json), so this preset is the reference, not the fast path.

env: curriculum
arms: [1, 4]
mode: static
num_envs: 16
env_threads: 1
torch_threads: 2
seed: 0

hidden: 256
actor_widths: [128, 64, 12]
critic_widths: [128, 64]
critic_layer_norm: false
actor_lr: 5.0e-4
critic_lr: 1.0e-3
gamma: 0.99
tau: 0.001
alpha: 0.001
min_variance: 1.0e-8
max_variance: 0.1
bc_weight: 0.0

batch: 4096
replay: 50000
warmup: 20000
env_steps_per_round: 1
updates_per_round: 1
expert_on_failure: true
expert_batch: 16
expert_from: start       # the task's start, as the original
expert_rewind: 40
demo_buffer: 0            # demonstrations share the replay buffer
demo_fraction: 0.5        # (unused without a demo buffer)
prefill_demonstrations: 0
bc_updates: 0
bc_lr: 0
critic_warmup_updates: 0

total_updates: 190000
time_limit: 0
log_every: 10
checkpoint_every: 200
eval_every: 500
eval_tasks: 100
eval_config: default
keep_checkpoints: 2
