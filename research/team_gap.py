"""Where a cloned team loses: each arm's own imitation, or the team's coordination.

A decentralized policy that imitates a centralized expert can fail a team task in two ways. Each
arm may follow the expert badly on its own (imprecise, or drifting into states the expert never
shows), or every arm may act sensibly while the arms disagree about the joint plan: which arm
goes first, which way round. This script separates the two. For each team size it runs every
task, whose expert demonstration (the training expert: shortest of 4 shortcut BiRRT searches)
reaches its targets in the env, three ways:

- ``expert``: every arm replays the demonstration (the reference; about 1 by construction);
- ``one``: one arm (task k: arm k mod n) acts on the policy, and the others replay the
  demonstration open loop (they hold still after its end and never react to the policy's arm);
- ``team``: every arm acts on the policy (the usual evaluation).

If ``one`` is near ``expert`` and ``team`` is far below, the arms imitate well alone and lose
together: coordination, which imitation of a centralized plan cannot give. If ``one`` is far
below ``expert`` too, each arm's own imitation is what fails. ``one`` is pessimistic: the
replaying arms do not give way to a policy arm that strays.

    python research/team_gap.py --policy runs/mix-policies/NAME.armadapl --arms 2-4 --tasks 300
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def _expert_actions(tasks, config, threads: int, attempts: int, clearance: float = 0.0) -> list:
    """Per task, the demonstration's actions (T, n, 6) when its execution reached the targets,
    else None."""
    from armada.bc import plan_demonstrations
    raw = plan_demonstrations(tasks.to_source(), np.arange(len(tasks)), config, threads, shortcut=True,
                              clearance=clearance, attempts=attempts)
    out, row = [], 0
    for k in range(len(tasks)):
        n, steps = int(raw["num_arms"][k]), int(raw["action_counts"][k])
        rows = raw["actions"][row:row + steps * n]
        row += steps * n
        out.append(rows.reshape(steps, n, 6) if raw["reached"][k] and steps > 0 else None)
    return out


def _run(policy, tasks, demos: list, mode: str, config, num_envs: int) -> dict:
    """Runs every task once in ``mode`` ("expert", "one" or "team"); returns success and collided
    per task."""
    import armada
    total = len(tasks)
    success = np.zeros(total, bool)
    collided = np.zeros(total, bool)
    for first in range(0, total, num_envs):
        idx = np.arange(first, min(total, first + num_envs))
        env = armada.VecEnv(num_envs=len(idx), tasks=tasks.select(idx), config=config, threads=1,
                            task_order="sequential")
        obs, _ = env.reset(seed=0)
        keys = np.asarray(env.core.task_keys).astype(int)
        done = np.zeros(len(idx), bool)
        while not done.all():
            steps = np.asarray(env.core.episode_steps)
            actions = np.zeros(env.action_space.shape) if mode == "expert" else np.array(policy.act(obs), float)
            for e in range(len(idx)):
                k = first + keys[e]
                demo = demos[k]
                n = demo.shape[1]
                t = int(steps[e])
                replay = demo[t] if t < len(demo) else np.zeros((n, 6))
                if mode == "expert":
                    actions[e, :n] = replay
                elif mode == "one":
                    focus = k % n
                    keep = actions[e, focus].copy()
                    actions[e, :n] = replay
                    actions[e, focus] = keep
            obs, _, term, trunc, info = env.step(actions)
            for e in np.flatnonzero((term | trunc) & ~done):
                done[e] = True
                k = first + keys[e]
                success[k] = bool(info["success"][e])
                collided[k] = bool(term[e] and not info["success"][e])
    return {"success": success, "collided": collided}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default=None, help="policy file (default: the shipped ur5)")
    p.add_argument("--arms", default="2-4", help='team sizes, "2-4" or "3"')
    p.add_argument("--tasks", type=int, default=300, help="tasks per team size (generate_tasks seed 2000)")
    p.add_argument("--attempts", type=int, default=4, help="BiRRT searches per demonstration (the shortest is kept)")
    p.add_argument("--clearance", type=float, default=0.0,
                   help="the demonstrations keep this gap (m) between arms where they can (BCOptions.clearance)")
    p.add_argument("--threads", type=int, default=1, help="planning threads")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--out", type=Path, default=None, help="JSON-lines file to append each size's row to")
    a = p.parse_args(argv)
    import armada
    from armada.envs import load_env_config
    lo, _, hi = a.arms.partition("-")
    sizes = range(int(lo), int(hi or lo) + 1)
    if a.tasks < 1 or min(sizes) < 1:
        p.error("expected --tasks >= 1 and team sizes >= 1")
    policy = armada.Policy.load(a.policy) if a.policy else armada.pretrained_policy()
    config = load_env_config(None)
    for n in sizes:
        t0 = time.perf_counter()
        tasks = armada.generate_tasks(a.tasks, arms=(n, n), seed=2000)
        demos = _expert_actions(tasks, config, a.threads, a.attempts, a.clearance)
        keep = np.array([d is not None for d in demos])
        tasks = tasks.select(np.flatnonzero(keep))
        demos = [d for d in demos if d is not None]
        row = {"policy": a.policy or "ur5", "arms": n, "clearance": a.clearance, "tasks": int(keep.size),
               "demonstrated": int(keep.sum())}
        for mode in ("expert", "one", "team"):
            r = _run(policy, tasks, demos, mode, config, a.num_envs)
            row[mode] = float(r["success"].mean())
            row[f"{mode}_collided"] = float(r["collided"].mean())
        row["seconds"] = round(time.perf_counter() - t0, 1)
        print(json.dumps(row), flush=True)
        if a.out is not None:
            a.out.parent.mkdir(parents=True, exist_ok=True)
            with a.out.open("a") as f:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
