# armada's fast preset for a small CPU budget: the expert is cheap here (hundreds of
# demonstrations per second), an update is not, so the policy starts from behaviour cloning on
# plentiful demonstrations and SAC fine-tunes it RLPD-style (Ball, Smith, Kostrikov, Levine,
# ICML 2023): half of every batch from the demonstration buffer, LayerNorm in the critics,
# critics warmed up before the actor follows them, a slower actor and a behaviour-cloning term
# that keeps it near the demonstrations while the critics are still poor (without them the
# first SAC updates undid the warm start: 1-arm held-out success fell to 1%). A failed task's
# demonstration is planned from its start and from a state the failed episode visited, so the
# demonstrations cover the states the policy drifts into. Smaller batches than the paper buy
# more updates per hour.
#
# The imitation stage is what makes teams work (docs/results/training/imitation.md): the network
# gets the target relative to its end effector (an input feature), the expert's paths are
# shortcut (canonical demonstrations), and DAgger rounds label the states the cloned policy
# visits with the expert. Cloning on the raw observation reached 0% at two arms; with these,
# 73% (3k demonstrations, 8k steps).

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
critic_layer_norm: true
actor_lr: 1.0e-4
critic_lr: 1.0e-3
gamma: 0.99
tau: 0.005
alpha: 0.001
min_variance: 1.0e-8
max_variance: 0.1
# The behaviour-cloning term's weight relative to the actor's SAC terms, which are divided by the
# batch's mean |Q| (TD3+BC-style), so it keeps its pull as the critics' values grow. A fixed
# weight (30, unnormalised) let SAC's early gain fall away after 2k updates (0.725 to 0.535-0.655
# held out); normalised, held-out success stayed at 0.71-0.75 for 8k updates (sac.md).
bc_weight: 150.0
bc_normalize_q: true
features: [relative_target]

batch: 256
replay: 200000
warmup: 2000
env_steps_per_round: 4
updates_per_round: 1
expert_on_failure: true
expert_batch: 16
expert_from: both
expert_shortcut: true
# Every demonstration is the shortest of 4 shortcut BiRRT searches: a more canonical answer for
# a start and goal, which a squared-error clone averages less (imitation.md: 0.69 to 0.79 on the
# 1-4 mix; the warm start 0.605 to 0.670).
expert_attempts: 4
expert_rewind: 40
demo_buffer: 2000000
demo_fraction: 0.5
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
# Checkpoints leave the multi-GB demonstration buffer out (a resume replans the warm-start
# demonstrations from their task keys, about 40 s): gradient updates then take 73% of a run's
# wall time, against 63% with the buffer in every checkpoint (docs/results/training/sac.md).
checkpoint_demonstrations: false
