"""Learning curves of several training runs in one figure (armada.train.plot_learning_curves):
success against env steps and against wall time, per team size for runs on a mix.

    python research/plot_training.py --out docs/results/training/sac.png \
        "lr 1e-4=runs/fast-2cm" "lr 3e-5=runs/fast-2cm-slow"

Each run is LABEL=PATH, PATH a run directory or a log CSV (as committed in docs/results/training).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="LABEL=PATH (a run directory or its log.csv copy)")
    p.add_argument("--out", type=Path, required=True, help="PNG to write")
    p.add_argument("--per-size", action="store_true", help="also each team size's held-out success (dashed)")
    args = p.parse_args(argv)
    from armada.train import plot_learning_curves
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        for k, item in enumerate(args.runs):
            label, sep, path = item.partition("=")
            if not sep or not label or not path:
                p.error(f"expected LABEL=PATH, got {item!r}")
            path = Path(path)
            if path.is_file():  # a log CSV: give it a run directory of its own
                run = Path(tmp) / str(k)
                run.mkdir()
                shutil.copy(path, run / "log.csv")
                path = run
            elif not (path / "log.csv").exists():
                p.error(f"{path} is neither a log CSV nor a run directory with a log.csv")
            runs[label] = path
        args.out.parent.mkdir(parents=True, exist_ok=True)
        plot_learning_curves(runs, args.out, per_size=args.per_size or None)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
