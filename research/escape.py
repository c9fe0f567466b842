"""Escaping, measured: the shipped planner with and without armada.Escape on generated tasks.

For each team size n, the tasks are generate_tasks(N, arms=(n, n), seed=5000 + n) (6000 + n with
--dynamic), never the test set, so the escape's settings are chosen off it. Each row runs the
shipped spec with the escape settings given (0: no escape), through run_episodes (16 envs,
one thread), and prints success, collisions and time-outs; --out appends the rows as JSON lines.

    python research/escape.py --arms 4 6 8 10 --tasks 200 --settings 0 50,0.02,25 --out rows.jsonl
    python research/escape.py --settings 50,0.02,25,1,0.5     # held escaping arms retreat 0.5 rad
    python research/escape.py --smoke      # a tiny run, for the tests
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def run(arms: int, tasks: int, window: int, progress: float, steps: int, step: float = 1.0, retreat: float = 0.0,
        dynamic: bool = False, max_steps: int | None = None) -> dict:
    """One row: the shipped spec with escape (window, progress, steps, step, retreat) on the size's tasks."""
    import armada
    ts = armada.generate_tasks(tasks, arms=(arms, arms), seed=(6000 if dynamic else 5000) + arms,
                               mode="dynamic" if dynamic else "static")
    spec = armada.pretrained_spec().replace(escape=window, escape_progress=progress, escape_steps=steps,
                                            escape_step=step, escape_retreat=retreat)
    planner = spec.build(armada.pretrained_policy(), seed=0)
    config = None
    if max_steps is not None:
        config = armada.EnvConfig()
        config.max_steps = int(max_steps)
    t = time.perf_counter()
    r = armada.run_episodes(planner, ts, config=config, num_envs=16)
    escape = planner.planner if isinstance(planner.planner, armada.Escape) else None
    return {"arms": arms, "tasks": tasks, "dynamic": dynamic, "window": window, "progress": progress, "steps": steps,
            "step": step, "retreat": retreat,
            "success": float(r["success"].mean()), "collided": float(r["collided"].mean()),
            "truncated": float(r["truncated"].mean()), "deadlock_at_end": float(r["deadlock_at_end"].mean()),
            "escapes": escape.escapes if escape else 0, "retreats": escape.retreats if escape else 0,
            "seconds": round(time.perf_counter() - t, 1)}


def _setting(text: str) -> tuple:
    """"0" (no escape) or "WINDOW,PROGRESS,STEPS[,STEP[,RETREAT]]"."""
    if text == "0":
        return 0, 0.02, 25, 1.0, 0.0
    parts = text.split(",")
    if len(parts) not in (3, 4, 5):
        raise SystemExit(f"expected an escape setting 0 or WINDOW,PROGRESS,STEPS[,STEP[,RETREAT]], got {text!r}")
    step = float(parts[3]) if len(parts) > 3 else 1.0
    retreat = float(parts[4]) if len(parts) > 4 else 0.0
    return int(parts[0]), float(parts[1]), int(parts[2]), step, retreat


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", type=int, nargs="+", default=[4, 6, 8, 10])
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--settings", nargs="+", default=["0", "50,0.02,25"],
                   help="escape settings: 0 (none) or WINDOW,PROGRESS,STEPS[,STEP[,RETREAT]] (STEP: largest joint "
                        "step, rad; RETREAT: a held escaping arm's largest step toward home, rad)")
    p.add_argument("--dynamic", action="store_true", help="moving targets (seeds 6000 + n)")
    p.add_argument("--out", default=None, help="JSON lines file to append the rows to")
    p.add_argument("--smoke", action="store_true", help="4 two-arm tasks of 60 steps, with and without escape")
    a = p.parse_args(argv)
    jobs = ([(2, 4, (w, 0.02, 5, 1.0, r), 60) for w, r in ((0, 0.0), (10, 0.5))] if a.smoke else
            [(n, a.tasks, _setting(s), None) for n in a.arms for s in a.settings])
    rows = []
    for arms, tasks, setting, max_steps in jobs:
        row = run(arms, tasks, *setting, dynamic=a.dynamic, max_steps=max_steps)
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.out:
            with open(a.out, "a") as f:
                f.write(json.dumps(row) + "\n")
    return 0 if all(np.isfinite(r["success"]) for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
