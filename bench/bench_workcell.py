#!/usr/bin/env python3
"""Workcells closed loop on one thread: the env and the shipped planner (network, homing, team
safety filter) stepping one 16-, 32- or 64-arm line, in steps per second and in microseconds
per arm and step, beside the random-walk 10-arm teams of the paper's test set. Goals (issue 31):
a 64-arm team at >= 100 steps/s on one core, and its per-arm cost no higher than at 10 arms.

Each case runs whole episodes from the start of generated tasks (the planner's own actions, so
the arms move as they do in an evaluation) until ``--steps`` steps have run, and its time is
the best of ``--rounds`` such runs.

Usage: python bench/bench_workcell.py --out bench/results/workcell.json [--smoke]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import armada  # noqa: E402

from bench_results import machine, write_json  # noqa: E402


def closed_loop(tasks: armada.TaskSet, steps: int, spec=None) -> tuple[float, int, int]:
    """(seconds, steps, arm-steps) of the env and the shipped planner (run as ``spec``; None: as
    shipped) over ``steps`` steps."""
    env = armada.VecEnv(num_envs=1, tasks=tasks, threads=1, task_order="sequential")
    planner = armada.pretrained_planner(seed=0, spec=spec)
    obs, _ = env.reset(seed=0)
    arm_steps = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        arm_steps += int((obs["length"] > 0).sum())
        obs, *_ = env.step(planner.act(obs))
    return time.perf_counter() - t0, steps, arm_steps


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/workcell.json")
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    armada.PlannerSpec.add_arguments(p)  # the planner: the shipped spec, changed by these flags
    a = p.parse_args(argv)
    spec = armada.PlannerSpec.from_arguments(a, base=armada.pretrained_spec()) or armada.pretrained_spec()
    steps, rounds = (5, 1) if a.smoke else (a.steps, a.rounds)
    cases = [("random", 10, armada.generate_tasks(8, arms=(10, 10), seed=30010, threads=1))]
    for n in ([16] if a.smoke else [16, 32, 64]):
        cases.append(("line", n, armada.generate_tasks(8, arms=(n, n), seed=40000 + n, layout="line", threads=1)))
    rows = []
    for layout, n, tasks in cases:
        best = None
        for _ in range(rounds):
            r = closed_loop(tasks, steps, spec)
            best = r if best is None or r[0] < best[0] else best
        seconds, done, arm_steps = best
        row = {"layout": layout, "arms": n, "steps": done, "steps_per_s": done / seconds,
               "us_per_arm_step": 1e6 * seconds / arm_steps}
        rows.append(row)
        print(f"  {layout:6s} {n:2d} arms: {row['steps_per_s']:7.1f} steps/s, {row['us_per_arm_step']:6.1f} us per arm "
              f"and step (env + planner)", flush=True)
    ten = rows[0]["us_per_arm_step"]
    for row in rows:
        row["per_arm_over_10_arms"] = row["us_per_arm_step"] / ten
    write_json(a.out, {"machine": machine(), "threads": 1, "planner": "shipped (pretrained_planner())",
                       "spec": spec.to_dict(),
                       "goal": ">= 100 steps/s at 64 arms; per-arm cost at 64 arms <= at 10 arms (issue 31)",
                       "rows": rows, "smoke": a.smoke})
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
