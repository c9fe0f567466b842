"""How a planner fails: runs it on tasks of one team size and classifies every collision by the
final contact, checked with a collision checker per arm (self or ground contact) and per pair of
arms (arm-arm contact), with the step at which it happened. For each arm-arm collision it also
replays the last step with each of the two arms moved alone, the other held where it was: where
one arm's step alone already touches the other (or comes within --clearance of it), a filter that
checks each arm against its neighbours' current joints should have stopped it; where only the two
steps together touch, the arms met while both moved.

    python research/failure_modes.py --arms 4                       # the network alone, 200 tasks
    python research/failure_modes.py --arms 10 --spec ur5 --tasks-file data/test-static-7-10.tasks
    python research/failure_modes.py --arms 2 --policy runs/x/policy.armadapl --tasks 100
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def _separation(armada, bases, qa, qb) -> float:
    """Two arms' separation (m; negative: penetrating) at joints qa and qb."""
    return float(armada.CollisionChecker(armada.Team(bases)).arm_distance(np.stack([qa, qb])))


def failure_modes(policy, tasks, threads: int = 1, clearance: float = 0.01) -> dict:
    """Success, time-out and collision rates of ``policy`` (anything with ``act(obs)``) on
    ``tasks`` (one team size, run once each in order) and the collisions by kind: "self/ground"
    (an arm alone collides), "arm-arm" (only pairs of arms do) or "both", with the median step of
    the collisions. Arm-arm collisions are split by the last step replayed with one arm moved at
    a time: "one step alone" (one arm's step, the other held, ends within ``clearance`` of it)
    or "both steps"; ``pairs`` lists each such pair's separations (m) before the step, with each
    arm moved alone and after."""
    import armada
    n = len(tasks)
    arms = int(tasks.arm_counts[0])
    if not np.all(tasks.arm_counts == arms):
        raise ValueError("expected tasks of one team size")
    env = armada.VecEnv(num_envs=min(16, n), tasks=tasks, threads=threads, task_order="sequential")
    obs, _ = env.reset(seed=0)
    fresh = np.zeros(env.num_envs, bool)
    done_tasks, kinds, steps = set(), {"self/ground": 0, "arm-arm": 0, "both": 0}, []
    by_step, pairs = {"one step alone": 0, "both steps": 0}, []
    success = truncated = 0
    while len(done_tasks) < n:
        before = np.array(env.core.joint_positions)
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
            P = before[e, :arms]
            B = np.array(env.core.base_poses[e, :arms])
            alone = [armada.CollisionChecker(armada.Team(B[i:i + 1])).in_collision(Q[i:i + 1]) for i in range(arms)]
            touching = [(i, j) for i in range(arms) for j in range(i + 1, arms) if not alone[i] and not alone[j]
                        and armada.CollisionChecker(armada.Team(B[[i, j]])).in_collision(Q[[i, j]])]
            kinds["both" if any(alone) and touching else ("self/ground" if any(alone) else "arm-arm")] += 1
            steps.append(int(info["episode_steps"][e]))
            for i, j in touching:
                row = {"task": k, "step": int(info["episode_steps"][e]), "arms": [i, j],
                       "before": _separation(armada, B[[i, j]], P[i], P[j]),
                       "first_alone": _separation(armada, B[[i, j]], Q[i], P[j]),
                       "second_alone": _separation(armada, B[[i, j]], P[i], Q[j]),
                       "after": _separation(armada, B[[i, j]], Q[i], Q[j])}
                pairs.append({key: round(v, 4) if isinstance(v, float) else v for key, v in row.items()})
                by_step["one step alone" if min(row["first_alone"], row["second_alone"]) < clearance
                        else "both steps"] += 1
        fresh = term | trunc
    return {"arms": arms, "tasks": n, "success": success / n, "truncated": truncated / n,
            "collided": len(steps) / n, "collisions": kinds, "arm_arm_by_step": by_step,
            "median_collision_step": float(np.median(steps)) if steps else None, "pairs": pairs}


def main(argv=None) -> None:
    import armada
    from armada.pretrained import load_planner
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", type=int, default=4)
    p.add_argument("--tasks", type=int, default=200, help="tasks to generate (without --tasks-file)")
    p.add_argument("--tasks-file", default=None, help="a task file or directory: its tasks of --arms arms")
    p.add_argument("--seed", type=int, default=2000, help="task seed (default 2000)")
    p.add_argument("--policy", default=None, help="policy file (default: the shipped one)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--clearance", type=float, default=0.01,
                   help="a step alone ending nearer than this (m) counts as 'one step alone'")
    armada.PlannerSpec.add_arguments(p)
    a = p.parse_args(argv)
    spec = armada.PlannerSpec.from_arguments(a)
    if spec is None:  # no flag: the network alone, as it is
        planner = armada.Policy.load(a.policy) if a.policy else armada.pretrained_policy(num_arms=a.arms)
    else:
        planner = load_planner(a.policy, spec)
    if a.tasks_file:
        ts = armada.TaskSet.load(a.tasks_file)
        tasks = ts.select(np.flatnonzero(ts.arm_counts == a.arms))
        if len(tasks) == 0:
            p.error(f"{a.tasks_file} holds no task of {a.arms} arms")
    else:
        tasks = armada.generate_tasks(a.tasks, arms=(a.arms, a.arms), seed=a.seed)
    print(json.dumps(failure_modes(planner, tasks, a.threads, a.clearance)))


if __name__ == "__main__":
    main()
