"""``armada pick-and-place``: N seeded runs, their rows and a summary (resumable), locally or
as Ray tasks, with an optional video of the first run."""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import sys
from dataclasses import asdict
from pathlib import Path

from ..distributed import LOCAL, claim, run_chunks
from .run import PickAndPlaceOptions, run_one

ROWS, SUMMARY, MANIFEST_KIND = "runs.jsonl", "summary.json", "pick-and-place runs"


def _job(seed: int, options: dict) -> dict:
    """One run as a Ray task or a local call (a module-level function, so Ray can import it)."""
    try:
        return run_one(seed, options)
    except RuntimeError as e:  # a scene that cannot be set up (no start, no reachable grasp)
        return {"seed": seed, "success": False, "cause": f"setup: {e}", "objects": [], "in_tote": [], "knocked": [],
                "hit_tote": False, "phases": [], "steps": 0, "sim_seconds": 0.0, "wall_seconds": 0.0}


def summarize(rows: list) -> dict:
    """Success counting every run, and under the original's rule (runs that knocked an object or
    touched the tote left out), failure causes, and time per run."""
    n = len(rows)
    kept = [r for r in rows if not r["knocked"] and not r["hit_tote"]]
    causes = collections.Counter(r["cause"].split(":")[0] if r["cause"] else "success" for r in rows)

    def stats(key):
        values = [r[key] for r in rows]
        return {"mean": statistics.fmean(values), "median": statistics.median(values)} if values else {}
    return {"runs": n, "success": sum(r["success"] for r in rows) / n if n else float("nan"),
            "original_rule": {"runs": len(kept), "discarded": n - len(kept),
                              "success": sum(r["success"] for r in kept) / len(kept) if kept else float("nan")},
            "causes": dict(causes.most_common()), "knocked_runs": sum(bool(r["knocked"]) for r in rows),
            "sim_seconds": stats("sim_seconds"), "wall_seconds": stats("wall_seconds")}


def pick_and_place(runs: int, seed: int = 0, out=None, options: PickAndPlaceOptions | None = None,
                   ray_address: str | None = LOCAL, progress: bool = True, video=None) -> dict:
    """Runs ``runs`` seeded pick-and-place runs (seeds seed .. seed + runs - 1) and returns the
    summary (:func:`summarize`) with the rows under "rows". With ``out``, each row is appended
    to ``out/runs.jsonl`` as it finishes and the summary written to ``out/summary.json``; a rerun
    with the same arguments keeps the rows there and runs only the missing seeds. ``video``: a
    .gif or .mp4 path for the first run, rendered from the Bullet scene."""
    if int(runs) < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    options = options or PickAndPlaceOptions()
    # As JSON keeps them (tuples become lists), so that a rerun's parameters compare equal.
    params = json.loads(json.dumps({"runs": int(runs), "seed": int(seed), "options": asdict(options)}))
    done: dict = {}
    if out is not None:
        claim(out, params, MANIFEST_KIND)
        path = Path(out) / ROWS
        if path.exists():
            for line in path.read_text().splitlines():
                row = json.loads(line)
                done[row["seed"]] = row
    seeds = [s for s in range(int(seed), int(seed) + int(runs)) if s not in done]
    if video is not None:
        _video(seeds[0] if seeds else int(seed), options, video)
    from tqdm import tqdm
    bar = tqdm(total=int(runs), initial=len(done), unit="run", desc="pick-and-place", disable=not progress)

    def record(_: int, row: dict) -> None:
        done[row["seed"]] = row
        if out is not None:
            with open(Path(out) / ROWS, "a") as f:
                f.write(json.dumps(row) + "\n")
        rate = sum(r["success"] for r in done.values()) / len(done)
        bar.set_postfix(success=f"{rate:.2f}", last=row["cause"] or "success")
        bar.update(1)
    run_chunks(_job, [(s, asdict(options)) for s in seeds], record, ray_address=ray_address)
    bar.close()
    rows = [done[s] for s in sorted(done)]
    summary = summarize(rows)
    if out is not None:
        Path(out, SUMMARY).write_text(json.dumps({**params, **summary}, indent=2) + "\n")
    return {**summary, "rows": rows}


def _video(seed: int, options: PickAndPlaceOptions, path) -> None:
    """Writes a .gif or .mp4 of run ``seed`` (every other step, from the Bullet scene)."""
    import imageio.v2 as imageio
    row = run_one(seed, PickAndPlaceOptions(**{**asdict(options), "video_every": 2}))
    frames = row.pop("frames")
    os.makedirs(os.path.dirname(os.path.abspath(path)) or ".", exist_ok=True)
    if str(path).endswith(".mp4"):
        imageio.mimwrite(path, frames, fps=10)
    else:
        imageio.mimsave(path, frames, duration=0.1, loop=0)


def add_arguments(sub) -> None:
    """``armada pick-and-place``'s arguments."""
    p = sub.add_parser("pick-and-place", help="bin pick-and-place runs with four arms on Bullet physics "
                       "(pip install \"armada[pick-and-place]\")")
    p.add_argument("--runs", type=int, default=10, help="number of runs")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run (run k: seed + k)")
    p.add_argument("--out", default=None, help="directory for runs.jsonl and summary.json (resumable)")
    p.add_argument("--objects", nargs="+", default=(), help="objects to draw from (default: all seven)")
    p.add_argument("--planner", choices=["shipped", "joint"], default="shipped",
                   help="shipped: pretrained_planner(); joint: straight joint moves, avoiding nothing")
    p.add_argument("--homing", type=float, default=None, metavar="M",
                   help="the shipped planner's homing radius (m; default: the shipped spec's)")
    p.add_argument("--no-shield", action="store_true", help="run the planner without the scene shield")
    p.add_argument("--no-lookahead", action="store_true",
                   help="the scene shield without its physics rehearsal of each step (its kinematic checks alone)")
    p.add_argument("--video", default=None, metavar="PATH", help="write a .gif or .mp4 of the first run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run the runs as Ray tasks (on the cluster at ADDRESS, else a local one)")


def command(args: argparse.Namespace) -> int:
    """Runs ``armada pick-and-place``."""
    try:
        options = PickAndPlaceOptions(objects=tuple(args.objects), planner=args.planner, homing=args.homing,
                                      shield=not args.no_shield, lookahead=not args.no_lookahead)
        result = pick_and_place(args.runs, args.seed, args.out, options,
                                ray_address=LOCAL if args.ray is None else args.ray, progress=not args.quiet,
                                video=args.video)
    except (ValueError, ImportError) as e:
        print(f"armada pick-and-place: {e}", file=sys.stderr)
        return 2
    o = result["original_rule"]
    print(f"pick-and-place: {result['runs']} runs, success {result['success']:.1%} (every run); "
          f"{o['success']:.1%} of {o['runs']} under the original's rule ({o['discarded']} discarded); "
          f"causes {result['causes']}" + (f"; rows in {args.out}" if args.out else ""))
    return 0
