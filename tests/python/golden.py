"""Golden results: a fixed, seeded evaluation whose exact outcomes are committed, so that a change
that alters what a planner does (a refactor that should not, a C++ kernel rewritten) fails the
tests. ``test_golden.py`` compares; after a change that is meant to alter behaviour, rewrite
the file and say why in the commit:

    .venv/bin/python tests/python/golden.py --write      # rewrites golden/outcomes.json
    .venv/bin/python tests/python/golden.py              # compares, listing the tasks that differ

Each case is one planner on a fixed task set (generated from fixed seeds): per task, success,
collided, truncated and steps (compute time aside). The outcomes depend on floating point, so
they hold for the machine kind the project is built and tested on (-march=native).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

GOLDEN = Path(__file__).resolve().parent / "golden" / "outcomes.json"
COLUMNS = ("success", "collided", "truncated", "steps")
#: Team sizes of the static cases; the slow ones (the filtered baseline, moving targets) take fewer.
SIZES = (1, 2, 3, 4, 6, 8, 10)


class Case(NamedTuple):
    """One golden case: a planner (``run(tasks)`` gives an EvaluationResult) on ``per_size``
    tasks of each team size of ``sizes``, static or dynamic."""

    description: str
    run: Callable
    dynamic: bool = False
    sizes: tuple = SIZES
    per_size: int = 12


def tasks(case: Case):
    """A case's task set: ``per_size`` tasks of each size n, from seed 7000 + n (7100 + n dynamic)."""
    import armada
    return armada.TaskSet.concatenate([
        armada.generate_tasks(case.per_size, arms=(n, n), mode="dynamic" if case.dynamic else "static",
                              seed=(7100 if case.dynamic else 7000) + n, threads=1)
        for n in case.sizes])


def cases() -> dict:
    """The golden cases by name."""
    import armada
    from armada.pretrained import pretrained_path, pretrained_spec
    shipped = pretrained_spec()

    def evaluate(planner, **kwargs):
        return lambda ts: armada.evaluate(planner, ts, progress=False, threads=2, **kwargs)

    network = str(pretrained_path())
    return {
        "shipped": Case("the shipped planner, as evaluate runs it by default", evaluate("policy")),
        "shipped-dynamic": Case("the shipped planner on moving targets", evaluate("policy"), True, (2, 4), 8),
        "network": Case("the shipped network alone, deterministic",
                        evaluate("policy", policy=network, spec=armada.PlannerSpec())),
        "network-sampled": Case("the shipped network alone, sampled at its temperature",
                                evaluate("policy", policy=network,
                                         spec=armada.PlannerSpec(temperature=shipped.temperature))),
        "baseline-filtered": Case("the Jacobian baseline behind the shipped safety filter",
                                  evaluate("baseline", spec=armada.PlannerSpec(safety=shipped.safety)), False, (2, 4)),
        "birrt": Case("the centralized BiRRT, planned once and executed", evaluate("birrt")),
    }


def outcomes(name: str) -> dict:
    """The outcomes of case ``name`` now: {column: list per task} and num_arms."""
    case = cases()[name]
    ts = tasks(case)
    r = case.run(ts).records
    out = {c: [int(v) for v in r[c]] for c in COLUMNS}
    out["num_arms"] = [int(v) for v in ts.arm_counts]
    return out


def differences(name: str, expected: dict, got: dict) -> list[str]:
    """One line per task whose outcome differs."""
    lines = []
    for k in range(len(expected["steps"])):
        want = {c: expected[c][k] for c in COLUMNS}
        have = {c: got[c][k] for c in COLUMNS}
        if want != have:
            lines.append(f"{name} task {k} ({expected['num_arms'][k]} arms): committed {want}, now {have}")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--write", action="store_true", help="rewrite golden/outcomes.json from this build")
    p.add_argument("--case", action="append", help="only these cases (repeatable)")
    a = p.parse_args(argv)
    names = a.case or list(cases())
    committed = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
    failed = False
    for name in names:
        got = outcomes(name)
        rate = np.mean(got["success"])
        print(f"{name}: {len(got['steps'])} tasks, success {rate:.3f}", flush=True)
        if a.write:
            committed[name] = got
        elif name not in committed:
            print(f"  no committed outcomes for {name}", file=sys.stderr)
            failed = True
        else:
            diff = differences(name, committed[name], got)
            failed |= bool(diff)
            for line in diff:
                print("  " + line)
    if a.write:
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(committed, separators=(",", ":")) + "\n")
        print(f"wrote {GOLDEN}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
