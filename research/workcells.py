"""Workcells of 16-64 arms: success per task and per arm for the shipped planner, the network
alone and BiRRT, on lines, facing rows, grids and rings of UR5s (issue 31, item 5).

    python research/workcells.py --sizes 16,32,64 --layouts line,rows,grid,ring --tasks 20 \
        --out docs/results/workcells.jsonl --gif docs/results/workcell-line-32.gif

Each (layout, size) gets its own test set, ``generate_tasks(N, arms=(n, n), seed=SEED + n,
layout=LAYOUT, spacing=SPACING)``: fixed bases, each arm's start and target in the space it
shares with a neighbour. The planners run through ``run_episodes`` one episode at a time on one
thread, so the steps per second are the closed loop's (env and planner together). A collision
ends the episode for every arm, as in the paper's env, so an arm short of its target when a
neighbour collides counts as failed. ``--table FILE`` prints the Markdown table of a results file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import armada
from armada.episodes import run_episodes


def planners():
    """(name, factory) of the planners compared: a fresh planner per test set, sampling from seed 0."""
    return [("shipped", lambda: armada.pretrained_planner(seed=0)),
            ("network", lambda: armada.pretrained_planner(seed=0, spec=armada.PlannerSpec()))]


def run_set(layout: str, n: int, tasks: armada.TaskSet, birrt: bool, names=("shipped", "network")) -> list[dict]:
    rows = []
    for name, make in planners():
        if name not in names:
            continue
        planner = make()
        t0 = time.perf_counter()
        r = run_episodes(planner, tasks, num_envs=1, threads=1)
        wall = time.perf_counter() - t0
        rows.append({"layout": layout, "arms": n, "planner": name, "tasks": len(tasks),
                     "success": float(r["success"].mean()), "arm_success": float(r["arm_success"].mean()),
                     "collided": float(r["collided"].mean()), "timed_out": float(r["truncated"].mean()),
                     "steps": int(r["steps"].sum()), "steps_per_s": float(r["steps"].sum() / wall),
                     "difficulty": float(np.mean(tasks.difficulty))})
    if birrt:
        t0 = time.perf_counter()
        res = armada.evaluate("birrt", tasks, threads=1, progress=False)
        ok = np.asarray(res.records["success"], bool)
        rows.append({"layout": layout, "arms": n, "planner": "birrt (4000 iterations)", "tasks": len(tasks),
                     "success": float(ok.mean()), "arm_success": float(ok.mean()),
                     "collided": float(np.mean(res.records["collided"])),
                     "timed_out": float(np.mean(res.records["truncated"])),
                     "compute_s_mean": float(np.mean(res.records["compute_time"])),
                     "seconds": time.perf_counter() - t0,
                     "difficulty": float(np.mean(tasks.difficulty))})
    return rows


def table(rows: list[dict]) -> str:
    out = ["| layout | arms | planner | tasks | success per task | per arm | collided | timed out | closed-loop steps/s |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        speed = f"{r['steps_per_s']:.0f}" if "steps_per_s" in r else f"(plan {r['compute_s_mean']:.2f} s)"
        out.append(f"| {r['layout']} | {r['arms']} | {r['planner']} | {r['tasks']} | {r['success']:.3f} | "
                   f"{r['arm_success']:.3f} | {r['collided']:.3f} | {r['timed_out']:.3f} | {speed} |")
    return "\n".join(out)


def record_gif(path: str, n: int, layout: str, spacing: float, seed: int) -> dict:
    from armada.render import record_episode
    tasks = armada.generate_tasks(1, arms=(n, n), seed=seed, layout=layout, spacing=spacing, threads=1)
    env = armada.MultiArmEnv(tasks=tasks, render_mode="rgb_array")
    from armada.render import Renderer
    env.renderer = Renderer(1280, 400, azimuth=-90.0, elevation=25.0, zoom=2.3)  # looking across the line
    planner = armada.pretrained_planner(seed=0)
    out = record_episode(env, lambda obs: planner.act(obs), path, seed=0, every=2)
    return {"gif": path, "arms": n, "layout": layout, "steps": out["steps"], "success": out["success"],
            "reached": int(out["reached"].sum())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="16,32,64")
    p.add_argument("--layouts", default="line,rows,grid,ring")
    p.add_argument("--tasks", type=int, default=20, help="tasks per layout and size")
    p.add_argument("--spacing", type=float, default=0.8)
    p.add_argument("--seed", type=int, default=40000)
    p.add_argument("--no-birrt", action="store_true")
    p.add_argument("--planners", default="shipped,network", help="which of shipped, network to run")
    p.add_argument("--out", default=None, help="JSON lines to append to")
    p.add_argument("--gif", default=None, help="also record one 32-arm line episode of the shipped planner here")
    p.add_argument("--table", default=None, help="print the Markdown table of a results file and exit")
    args = p.parse_args(argv)
    names = args.planners.split(",") if args.planners else []
    unknown = sorted(set(names) - {name for name, _ in planners()})
    if unknown:
        p.error(f"unknown planners {unknown} (expected shipped, network)")
    if args.table:
        print(table([json.loads(x) for x in Path(args.table).read_text().splitlines() if x.strip()]))
        return 0
    rows = []
    for layout in args.layouts.split(","):
        for n in (int(x) for x in args.sizes.split(",")):
            tasks = armada.generate_tasks(args.tasks, arms=(n, n), seed=args.seed + n, layout=layout,
                                          spacing=args.spacing, threads=1)
            for row in run_set(layout, n, tasks, not args.no_birrt, names):
                row.update(spacing=args.spacing, seed=args.seed + n)
                rows.append(row)
                print(json.dumps(row), flush=True)
                if args.out:
                    with open(args.out, "a") as f:
                        f.write(json.dumps(row) + "\n")
    print(table(rows))
    if args.gif:
        print(json.dumps(record_gif(args.gif, 32, "line", args.spacing, args.seed + 32)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
