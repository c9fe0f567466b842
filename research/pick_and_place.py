"""The pick-and-place results page's table and picture (docs/results/pick_and_place.md).

The runs themselves are the product's command (``armada pick-and-place --runs N --seed S --out
DIR [--homing M]``); this study prints the page's table from their summaries and renders the
scene's picture.

    python research/pick_and_place.py --table runs/pnp-h0.05 runs/pnp-h1.0
    python research/pick_and_place.py --picture docs/results/pick-and-place.png --seed 200
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def table(dirs) -> str:
    """One row per run directory: its planner, runs, success (every run and the original's
    rule), the causes and the time per run."""
    lines = ["| planner | runs | success (every run) | original's rule (kept runs) | causes | sim s / run | wall s / run |",
             "|---|---|---|---|---|---|---|"]
    for d in dirs:
        s = json.loads((Path(d) / "summary.json").read_text())
        o = s["options"]
        homing = "shipped spec" if o["homing"] is None else f"homing {o['homing']:g} m"
        planner = f"{o['planner']} ({homing}{', shield' if o['shield'] else ''})"
        rule = s["original_rule"]
        causes = ", ".join(f"{k} {v}" for k, v in s["causes"].items())
        lines.append(f"| {planner} | {s['runs']} | {s['success']:.2f} | {rule['success']:.2f} ({rule['runs']}) | "
                     f"{causes} | {s['sim_seconds']['mean']:.1f} | {s['wall_seconds']['mean']:.1f} |")
    return "\n".join(lines)


def picture(path: str, seed: int) -> None:
    """The scene of run ``seed`` after setup: arms at their start, the objects at their spots."""
    import imageio.v2 as imageio

    from armada.pick_and_place import PickAndPlaceOptions
    from armada.pick_and_place.run import Run
    run = Run(seed, PickAndPlaceOptions(planner="joint"))
    try:
        run.draw_start()
        run.place_objects()
        w, h = 960, 640
        view = run.pb.computeViewMatrix([1.9, -1.6, 1.5], [0, 0, 0.15], [0, 0, 1])
        proj = run.pb.computeProjectionMatrixFOV(45, w / h, 0.1, 10)
        img = run.pb.getCameraImage(w, h, view, proj, renderer=run.p.ER_TINY_RENDERER)[2]
        imageio.imwrite(path, np.asarray(img, np.uint8).reshape(h, w, 4)[:, :, :3])
        print(f"wrote {path}: objects {run.object_names}")
    finally:
        run.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--table", nargs="+", default=None, metavar="DIR", help="run directories of armada pick-and-place")
    p.add_argument("--picture", default=None, help="write the scene's picture (PNG)")
    p.add_argument("--seed", type=int, default=200)
    a = p.parse_args(argv)
    if a.table:
        print(table(a.table))
    if a.picture:
        picture(a.picture, a.seed)
    if not (a.table or a.picture):
        p.error("nothing to do: give --table and/or --picture")
    return 0


if __name__ == "__main__":
    sys.exit(main())
