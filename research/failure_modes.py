"""How a policy fails: runs it on tasks of one team size and classifies every collision by the
final contact, checked with a collision checker per arm (self or ground contact) and per pair of
arms (arm-arm contact), with the step at which it happened.

    python research/failure_modes.py --arms 4                       # the shipped policy, 200 tasks
    python research/failure_modes.py --arms 2 --policy runs/x/policy.armadapl --tasks 100
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def failure_modes(policy, tasks, threads: int = 1) -> dict:
    """Success, time-out and collision rates of ``policy`` on ``tasks`` (one team size, run once
    each in order) and the collisions by kind: "self/ground" (an arm alone collides), "arm-arm"
    (only pairs of arms do) or "both", with the median step of the collisions."""
    import armada
    n = len(tasks)
    arms = int(tasks.arm_counts[0])
    if not np.all(tasks.arm_counts == arms):
        raise ValueError("expected tasks of one team size")
    env = armada.VecEnv(num_envs=min(16, n), tasks=tasks, threads=threads, task_order="sequential")
    obs, _ = env.reset(seed=0)
    fresh = np.zeros(env.num_envs, bool)
    done_tasks, kinds, steps = set(), {"self/ground": 0, "arm-arm": 0, "both": 0}, []
    success = truncated = 0
    while len(done_tasks) < n:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        for e in np.flatnonzero((term | trunc) & ~fresh):
            k = int(info["task_index"][e])
            if k >= n or k in done_tasks:
                continue
            done_tasks.add(k)
            if info["success"][e]:
                success += 1
                continue
            if trunc[e]:
                truncated += 1
                continue
            # The env has not reset yet: its joints are the colliding configuration.
            Q = np.array(env.core.joint_positions[e, :arms])
            B = np.array(env.core.base_poses[e, :arms])
            alone = [armada.CollisionChecker(armada.Team(B[i:i + 1])).in_collision(Q[i:i + 1]) for i in range(arms)]
            pair = any(armada.CollisionChecker(armada.Team(B[[i, j]])).in_collision(Q[[i, j]])
                       for i in range(arms) for j in range(i + 1, arms) if not alone[i] and not alone[j])
            kinds["both" if any(alone) and pair else ("self/ground" if any(alone) else "arm-arm")] += 1
            steps.append(int(info["episode_steps"][e]))
        fresh = term | trunc
    return {"arms": arms, "tasks": n, "success": success / n, "truncated": truncated / n,
            "collided": len(steps) / n, "collisions": kinds,
            "median_collision_step": float(np.median(steps)) if steps else None}


def main(argv=None) -> None:
    import armada
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", type=int, default=4)
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--seed", type=int, default=2000, help="task seed (default 2000)")
    p.add_argument("--policy", default=None, help="policy file (default: the shipped one)")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    policy = armada.Policy.load(a.policy) if a.policy else armada.pretrained_policy(num_arms=a.arms)
    tasks = armada.generate_tasks(a.tasks, arms=(a.arms, a.arms), seed=a.seed)
    print(json.dumps(failure_modes(policy, tasks, a.threads)))


if __name__ == "__main__":
    main()
