# Table 2, "No RL (BC)" (section 5.1): "a decentralized behavior cloned policy which maximizes the
# log-likelihood of expert actions given observations from expert observation-action pairs".
# BiRRT demonstrations of random 1-4-arm training tasks fill a demonstration buffer; the actor is
# cloned on them (each arm's observation and the expert's joint step, at the paper's batch and
# learning rate) and no SAC update follows. The cloning runs until bc_updates or time_limit; the
# policy it ends with is the row's (policy.armadapl; bc.armadapl when bc_updates completes).
# Paper: 0.403 / 0.685 / 0.645 / 0.852.
base: paper
demo_buffer: 1000000
prefill_demonstrations: 12000
bc_updates: 190000
bc_lr: 5.0e-4
total_updates: 0
# The demonstration buffer (2.6 GB) stays out of the checkpoints; a resume replans its
# demonstrations from their task keys (about a minute) instead of writing it every 200 steps.
checkpoint_demonstrations: false
