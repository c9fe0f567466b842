# Fig. 8 of the paper (Ha, Xu, Song, CoRL 2020): a behaviour-cloned policy trained further with
# RL but without expert demonstrations. armada's fast preset with its SAC stage cut off from the
# expert: the same warm start (BiRRT demonstrations cloned with DAgger, critics warmed up on
# them), then SAC whose batches hold no demonstrations, with no behaviour-cloning term pulling
# the actor toward them and no failed task planned by the expert. The paper's clone, so trained,
# fell to 0% and did not recover; its partner run is the fast preset itself (Table 2's
# "armada's recipe" row, research/table2.py --row armada-fast).
base: fast
expert_on_failure: false
demo_fraction: 0.0
bc_weight: 0.0
