"""Distils the shipped planner (network, homing, team filter) into its network on the 1-4 arm mix
(armada.distill), with a checkpoint per round.

    python research/distill.py --tasks 12000 --out runs/distill-1 [--resume] [--rounds 8]

Training tasks: generate_tasks(N, arms=(1, 4), seed=1000), the cloned network's own. The student
starts from the shipped network; each round's student is out/student.armadapl and its counts are
a line of out/rounds.jsonl. Evaluate the student with ``armada evaluate --policy
out/student.armadapl --spec none`` (the network alone) or ``--spec ur5`` (behind the shipped
homing and filter).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields

import armada
from armada.distill import DistillOptions, distill


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", type=int, default=12000, help="training tasks (1-4 arms, seed 1000)")
    p.add_argument("--out", required=True)
    p.add_argument("--resume", action="store_true")
    for f in fields(DistillOptions):
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    a = p.parse_args(argv)
    options = DistillOptions(**{f.name: getattr(a, f.name) for f in fields(DistillOptions)})
    tasks = armada.generate_tasks(a.tasks, arms=(1, 4), seed=1000)
    distill(tasks, options, out=a.out, resume=a.resume, progress=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
