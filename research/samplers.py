"""The planner on tasks of other samplers (issue 30, item 4): does its success hold on task
distributions it was not tuned on?

The project's sampler (``generate_tasks``) starts every IK at home, so start and goal share
home's IK branch. Each row here runs the shipped planner and the network alone on one of:

- ``own``: ``generate_tasks(N, arms=(n, n), seed=S + n)``, the reference;
- ``swapped``: the same tasks run backwards (``TaskSet.swapped``: start at the goal, reach for
  the start's pose);
- ``spread-1`` / ``spread-pi``: the same seeds with every IK started at home + U(-s, s) rad per
  joint (``TaskSamplerOptions.ik_seed_spread`` 1 and pi): other IK branches of the same kind of
  target points, so goal configurations far from home.

BiRRT (the project's expert, 4000 iterations) runs on the same tasks as the reference of what is
solvable. Rows go to --out as JSON lines.

    python research/samplers.py --arms 1 2 3 4 --tasks 100 --out docs/results/samplers.jsonl
    python research/samplers.py --smoke        # a tiny run, for the tests
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

#: The samplers: name -> IK seed spread (rad; None: the own tasks swapped).
SAMPLERS = {"own": 0.0, "swapped": None, "spread-1": 1.0, "spread-pi": math.pi}


def tasks_of(sampler: str, num: int, arms: int, seed: int):
    """``num`` static tasks of ``arms`` arms from ``sampler`` (module docstring)."""
    import armada
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}; expected one of {list(SAMPLERS)}")
    spread = SAMPLERS[sampler]
    options = armada.TaskSamplerOptions()
    options.ik_seed_spread = spread or 0.0
    tasks = armada.generate_tasks(num, arms=(arms, arms), seed=seed + arms, options=options)
    return tasks.swapped() if spread is None else tasks


def planners(which, policy: str | None = None):
    """name -> planner, for the names in ``which`` ("shipped", "network", "birrt"); ``policy``: a
    policy file to put in the shipped network's place (behind the shipped spec for "shipped")."""
    import armada
    network = armada.pretrained_policy() if policy is None else armada.Policy.load(policy)
    out = {}
    for name in which:
        if name == "shipped":
            out[name] = armada.pretrained_spec().build(network, seed=0)
        elif name == "network":
            out[name] = armada.PlannerSpec().build(network)
        elif name == "birrt":
            out[name] = "birrt"
        else:
            raise ValueError(f"unknown planner {name!r}; expected shipped, network or birrt")
    return out


def run(sampler: str, arms: int, num: int, seed: int, name: str, planner, max_steps: int | None = None,
        policy: str | None = None) -> dict:
    """One row: ``planner`` on ``num`` tasks of ``sampler``."""
    import armada
    tasks = tasks_of(sampler, num, arms, seed)
    config = None
    if max_steps is not None:
        config = armada.EnvConfig()
        config.max_steps = int(max_steps)
    t = time.perf_counter()
    if planner == "birrt":
        r = armada.evaluate("birrt", tasks, threads=1, progress=False).records
        success, collided, truncated = r["success"], r["collided"], r["truncated"]
    else:
        from armada.escape import forget
        forget(planner)
        r = armada.run_episodes(planner, tasks, config=config, num_envs=16)
        success, collided, truncated = r["success"], r["collided"], r["truncated"]
    home = np.asarray(armada.ArmModel.ur5().home)
    row = {"sampler": sampler, "arms": arms, "tasks": num, "seed": seed + arms, "planner": name}
    if policy is not None and planner != "birrt":
        row["policy"] = policy
    return {**row, "success": float(np.mean(success)), "collided": float(np.mean(collided)),
            "truncated": float(np.mean(truncated)),
            "goal_from_home": float(np.abs(tasks.goal - home).max(1).mean()),
            "seconds": round(time.perf_counter() - t, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--tasks", type=int, default=100)
    p.add_argument("--seed", type=int, default=7000, help="tasks of n arms use seed + n")
    p.add_argument("--samplers", nargs="+", default=list(SAMPLERS), choices=list(SAMPLERS))
    p.add_argument("--planners", nargs="+", default=["shipped", "network", "birrt"],
                   choices=["shipped", "network", "birrt"])
    p.add_argument("--policy", default=None,
                   help="a policy file in the shipped network's place (default: the shipped ur5)")
    p.add_argument("--out", default=None, help="JSON lines file to append the rows to")
    p.add_argument("--smoke", action="store_true", help="2 two-arm tasks of 40 steps per sampler")
    a = p.parse_args(argv)
    arms, num, max_steps = ([2], 2, 40) if a.smoke else (a.arms, a.tasks, None)
    made = planners(a.planners, a.policy)
    rows = []
    for n in arms:
        for sampler in a.samplers:
            for name, planner in made.items():
                row = run(sampler, n, num, a.seed, name, planner, max_steps, a.policy)
                rows.append(row)
                print(json.dumps(row), flush=True)
                if a.out:
                    with open(a.out, "a") as f:
                        f.write(json.dumps(row) + "\n")
    return 0 if all(0 <= r["success"] <= 1 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
