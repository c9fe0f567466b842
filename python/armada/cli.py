"""The ``armada`` command line.

``armada demo`` samples a multi-arm task (bases, start, goal), prints every arm's end-effector
pose and the collision verdicts of every backend on the straight joint-space edge from start to
goal, and draws the team's capsules to a PNG. (The learned policy replaces this once it exists.)

``armada generate-tasks`` writes a task data set (see :mod:`armada.tasks`).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _demo(args) -> int:
    import armada
    model = armada.ArmModel.ur5()
    # A task from the paper's sampler: random-walk bases, start and goal from IK toward random
    # points of each arm's workspace.
    task = armada.generate_tasks(1, arms=args.arms, seed=args.seed)[0]
    bases, start, goal = task.base_poses, task.start, task.goal
    team = armada.Team(bases)
    checker = armada.CollisionChecker(team)
    print(f"armada demo: {args.arms} UR5 arms, seed {args.seed}, task difficulty {task.difficulty:.3f} "
          f"({armada.difficulty_bin(task.difficulty)}), backends {armada.available_collision_backends()}")
    for name, Q in (("start", start), ("goal", goal)):
        print(f"\n{name} configuration:")
        for i in range(args.arms):
            pose = model.ee_pose(Q[i], bases[i])
            print(f"  arm {i}: base ({bases[i, 0]:+.2f}, {bases[i, 1]:+.2f})  ee position "
                  f"({pose[0]:+.3f}, {pose[1]:+.3f}, {pose[2]:+.3f})")
    # The straight joint-space edge start -> goal: verdicts of every backend, with timings.
    print("\nstraight edge start -> goal, checked at 0.05 rad:")
    for backend in armada.available_collision_backends():
        c = armada.CollisionChecker(team, backend)
        t0 = time.perf_counter()
        hit = c.motion_in_collision(start, goal, 0.05)
        dt = time.perf_counter() - t0
        print(f"  {backend:7s} edge {'COLLIDES' if hit else 'free':8s}  {c.checks:4d} checks  "
              f"{1e6 * dt / max(c.checks, 1):7.2f} us/check")
    steps = max(1, int(np.ceil(np.abs(goal - start).max() / 0.05)))
    path = start + (goal - start) * (np.arange(steps + 1) / steps)[:, None, None]
    first = next((k for k, Q in enumerate(path) if checker.in_collision(Q)), None)
    if first is not None:
        arms = np.flatnonzero(checker.colliding_arms(path[first]))
        print(f"  first collision at sample {first}/{steps}, arms {arms.tolist()}, "
              f"min distance {checker.min_distance(path[first]):+.4f} m")
    if args.out:
        _draw(model, bases, path[first] if first is not None else goal, args.out,
              checker.colliding_arms(path[first] if first is not None else goal))
        print(f"\nwrote {args.out}")
    return 0


# Arm colours; red is kept for colliding arms.
_PALETTE = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
            "tab:olive", "tab:cyan"]


def _draw(model, bases, Q, path, colliding) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i, (base, q) in enumerate(zip(bases, Q)):
        color = "tab:red" if colliding[i] else _PALETTE[i % len(_PALETTE)]
        for a0, a1, a2, b0, b1, b2, r in model.capsules(q, base):
            ax.plot([a0, b0], [a1, b1], [a2, b2], color=color, linewidth=max(1.0, r * 120), alpha=0.6,
                    solid_capstyle="round")
        ee = model.ee_pose(q, base)
        ax.scatter(*ee[:3], color="k", s=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("armada demo: capsules (red = colliding arm)")
    lo, hi = bases[:, :2].min() - 1.0, bases[:, :2].max() + 1.0
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_zlim(0, max(1.2, 0.5 * (hi - lo)))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _parse_arms(text: str) -> tuple[int, int]:
    lo, _, hi = text.partition("-")
    try:
        return int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected arms as N or MIN-MAX, got {text!r}") from None


def _generate_tasks(args) -> int:
    """Chunked, resumable generation: chunk k holds tasks [k*chunk, (k+1)*chunk) and depends only
    on (seed, task index), so an interrupted run resumes by skipping the chunks already written."""
    import json
    import os

    from tqdm import tqdm

    import armada
    os.makedirs(args.out, exist_ok=True)
    params = {"num": args.num, "arms": list(args.arms), "mode": args.mode, "seed": args.seed, "chunk": args.chunk,
              "format_version": armada.tasks.VERSION}
    manifest = os.path.join(args.out, "manifest.json")
    if os.path.exists(manifest):
        with open(manifest) as f:
            old = json.load(f)
        if old != params:
            print(f"error: {args.out} holds a different data set {old}; choose another --out", file=sys.stderr)
            return 2
    else:
        with open(manifest, "w") as f:
            json.dump(params, f, indent=2)
    chunks = range((args.num + args.chunk - 1) // args.chunk)
    bar = tqdm(total=args.num, unit="task", desc="generate-tasks")
    t0 = time.perf_counter()
    for k in chunks:
        path = os.path.join(args.out, f"chunk_{k:06d}.tasks")
        count = min(args.chunk, args.num - k * args.chunk)
        if os.path.exists(path):
            try:
                if len(armada.TaskSet.load(path)) == count:
                    bar.update(count)
                    continue
            except ValueError:
                pass  # damaged (interrupted write of an older version): regenerate
        ts = armada.generate_tasks(count, arms=args.arms, mode=args.mode, seed=args.seed, threads=args.threads,
                                   first=k * args.chunk)
        ts.save(path)
        bar.update(count)
    bar.close()
    full = armada.TaskSet.load(args.out)
    summary = full.summary()
    summary["parameters"] = params
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{len(full)} tasks in {args.out} ({time.perf_counter() - t0:.1f} s this run); summary.json written")
    for n, s in summary["by_arm_count"].items():
        print(f"  {n} arms: {s['tasks']} tasks, bins {s['bins']}")
    if args.jsonl:
        full.to_jsonl(os.path.join(args.out, "tasks.jsonl"))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="armada", description="Decentralized multi-arm motion planning")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="show a random multi-arm team: kinematics and collision verdicts")
    demo.add_argument("--arms", type=int, default=4, help="number of arms (default 4)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="armada_demo.png", help="PNG to write ('' for none)")
    gen = sub.add_parser("generate-tasks", help="generate a task data set (resumable)")
    gen.add_argument("--out", required=True, help="output directory (chunk files, manifest, summary)")
    gen.add_argument("--num", type=int, required=True, help="number of tasks")
    gen.add_argument("--arms", type=_parse_arms, default=(1, 4), help="arm count N or range MIN-MAX (default 1-4)")
    gen.add_argument("--mode", choices=["static", "dynamic"], default="static")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    gen.add_argument("--chunk", type=int, default=10000, help="tasks per chunk file")
    gen.add_argument("--jsonl", action="store_true", help="also export tasks.jsonl")
    args = parser.parse_args(argv)
    if args.command == "generate-tasks":
        if args.num < 1 or args.chunk < 1:
            parser.error("--num and --chunk must be positive")
        return _generate_tasks(args)
    if args.command == "demo":
        if args.arms < 1:
            parser.error("--arms must be at least 1")
        return _demo(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
