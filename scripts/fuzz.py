#!/usr/bin/env python3
"""The long fuzz campaign over the Python entry points (tests/python/fuzz_targets.py): ``--cases``
inputs in total, split evenly over the targets, each target's inputs drawn by Hypothesis from
its own seed. Any crash ends the process (that is the finding); a property failure (an exception
outside the allowed rejections, or one without a message) or a hang (past ``--deadline`` ms)
is reported with the falsifying input and exits 1. The result (cases and outcomes per target,
seconds) goes to ``--out``.

    python scripts/fuzz.py --cases 1000000 --out docs/results/fuzz/fuzz-result.json   # the last result is committed there
    python scripts/fuzz.py --cases 240 --targets team birrt_plan      # a quick look
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "python"))

from hypothesis import HealthCheck, given, seed, settings, strategies as st  # noqa: E402

import fuzz_targets  # noqa: E402


def run_target(name: str, cases: int, seed_value: int, deadline_ms: int) -> dict:
    target = fuzz_targets.TARGETS[name]
    outcomes: Counter = Counter()

    @seed(seed_value)
    @settings(max_examples=cases, deadline=deadline_ms, database=None, suppress_health_check=list(HealthCheck),
              phases=["generate"])
    @given(st.data())
    def run(data):
        outcomes[target(data)] += 1

    t0 = time.perf_counter()
    run()
    return {"cases": sum(outcomes.values()), "seconds": round(time.perf_counter() - t0, 2), "outcomes": dict(outcomes)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", type=int, default=1_000_000, help="inputs in total, split over the targets")
    p.add_argument("--targets", nargs="*", default=sorted(fuzz_targets.TARGETS), choices=sorted(fuzz_targets.TARGETS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--deadline", type=int, default=10_000, help="ms one input may take (longer counts as a hang)")
    p.add_argument("--out", default=None, help="JSON file for the result")
    p.add_argument("--merge", nargs="+", default=None, metavar="RESULT",
                   help="combine the results of campaigns run side by side (disjoint targets) into --out and exit")
    a = p.parse_args(argv)
    if a.merge:
        parts = [json.loads(Path(f).read_text()) for f in a.merge]
        merged = {"targets": {}, "seeds": [r["seed"] for r in parts], "asan": all(r.get("asan") for r in parts),
                  "cases_per_target": parts[0]["cases_per_target"], "processes": len(parts)}
        for r in parts:
            overlap = set(r["targets"]) & set(merged["targets"])
            if overlap:
                raise SystemExit(f"--merge: targets {sorted(overlap)} appear in more than one result")
            merged["targets"].update(r["targets"])
        merged["cases"] = sum(r["cases"] for r in parts)
        merged["seconds"] = max(r["seconds"] for r in parts)  # wall time of the side-by-side runs
        merged["failures"] = 0  # a failure exits before a result is written
        if a.out:
            Path(a.out).write_text(json.dumps(merged, indent=1) + "\n")
            print(f"wrote {a.out}: {merged['cases']} cases over {len(merged['targets'])} targets")
        return 0
    per = max(1, a.cases // len(a.targets))
    result = {"cases_per_target": per, "seed": a.seed, "targets": {}, "asan": "asan" in os.environ.get("LD_PRELOAD", "")}
    t0 = time.perf_counter()
    for k, name in enumerate(a.targets):
        r = run_target(name, per, a.seed * 1000 + k, a.deadline)
        result["targets"][name] = r
        print(f"{name:20s} {r['cases']:8d} cases {r['seconds']:8.1f} s  {r['outcomes']}", flush=True)
    result["cases"] = sum(r["cases"] for r in result["targets"].values())
    result["seconds"] = round(time.perf_counter() - t0, 1)
    print(f"{result['cases']} cases in {result['seconds']} s: no crash, no hang, every rejection with a message")
    if a.out:
        Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
