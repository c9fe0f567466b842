# The paper's SAC semantics from the fast preset's warm start, at a CPU batch: the recipe of the
# learning issue's item 2 ("SAC + expert demonstrations on failure + curriculum + team reward,
# starting from the fixed behaviour cloning"). The warm start is the fast preset's (12k shortest-
# of-4 shortcut demonstrations, cloning with the relative target, 4 DAgger rounds, critics warmed
# up on its buffer); SAC then runs as the paper's: no behaviour-cloning term, no demonstration
# share in the batches, every failed task's demonstration (from its start) into the replay buffer,
# one env step per update, the paper's learning rates, Polyak factor and un-normalised critics.
# The batch is 256 instead of 4096, the one change a CPU needs (1.5 s per update at 4096 on one
# thread). Compare with the fast preset's curves (docs/results/training/sac.md).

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
bc_normalize_q: false
features: [relative_target]

batch: 256
replay: 50000
warmup: 2000
env_steps_per_round: 1
updates_per_round: 1
expert_on_failure: true
expert_batch: 16
expert_from: start
expert_shortcut: true
expert_attempts: 4
expert_rewind: 40
expert_into: replay        # on-failure demonstrations share the replay buffer, as the paper's
demo_buffer: 2000000
demo_fraction: 0.0
prefill_demonstrations: 12000
bc_updates: 12000
bc_lr: 1.0e-3
bc_dagger_rounds: 4
bc_dagger_tasks: 2000
bc_dagger_states: 4
bc_dagger_updates: 3000
critic_warmup_updates: 2000

total_updates: 20000
time_limit: 0
log_every: 20
checkpoint_every: 2000
eval_every: 1000
eval_tasks: 200
eval_config: default
keep_checkpoints: 2
checkpoint_demonstrations: false
