#!/usr/bin/env python3
"""The hot path against the code before: env steps and the expert's batch job through two builds
of bench_env (``--before``: a build of the earlier commit, ``--after``: this one), run in
alternation so that both see the same machine load, plus the batched collision check of this
build (one in_collision_batch call against one query per configuration, bench_collision).

What changed between the builds is named by ``--change`` and recorded with the numbers. One
thread throughout (1-thread rows of BM_EnvStep; plan_experts on one thread).

    git worktree add /tmp/base BASE_COMMIT && cmake -S /tmp/base -B /tmp/base/build -DARMADA_BUILD_BENCHMARKS=ON \\
        && cmake --build /tmp/base/build --target bench_env
    python bench/bench_hot_path.py --before /tmp/base/build/bench/bench_env \\
        --after build/cpp-tests/bench/bench_env --collision build/cpp-tests/bench/bench_collision \\
        --out bench/results/hot_path.json
    python bench/bench_hot_path.py --smoke ...            # one short round, proves the pipeline
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_results import machine, write_json  # noqa: E402


def run(binary: str, filt: str, min_time: float) -> list[dict]:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as tmp:
        path = tmp.name
    subprocess.run([binary, f"--benchmark_filter={filt}", f"--benchmark_min_time={min_time}",
                    f"--benchmark_out={path}", "--benchmark_out_format=json"], check=True, stdout=subprocess.DEVNULL)
    with open(path) as f:
        out = json.load(f)["benchmarks"]
    os.unlink(path)
    return out


def env_rows(binary: str, smoke: bool, filt: str | None = None, min_time: float = 0.5) -> dict:
    """name -> (value, unit): arm-steps/s of BM_EnvStep (1 thread), tasks/s of BM_PlanExperts."""
    if filt is None:
        filt = "arms:1/threads:1/large:0|PlanExperts/arms:1/" if smoke else "threads:1/|PlanExperts"
    rows = {}
    for b in run(binary, filt, 0.01 if smoke else min_time):
        name = b.get("run_name", b["name"])
        m = re.match(r"BM_EnvStep/arms:(\d+)/threads:1/large:(\d)", name)
        if m:
            size = "large" if m[2] == "1" else "small"
            rows[f"env step, {m[1]} arms, {size} actions (arm-steps/s)"] = b["arm_steps_per_s"]
        m = re.match(r"BM_PlanExperts/arms:(\d+)", name)
        if m:
            rows[f"plan_experts, {m[1]} arms (tasks/s)"] = b["items_per_second"]
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before", required=True, help="bench_env of the earlier build")
    p.add_argument("--after", required=True, help="bench_env of this build")
    p.add_argument("--collision", required=True, help="bench_collision of this build")
    p.add_argument("--rounds", type=int, default=3, help="alternating runs of each build")
    p.add_argument("--change", default="", help="what differs between the builds (recorded)")
    p.add_argument("--filter", default=None,
                   help="benchmark filter of the env rows (default: every 1-thread BM_EnvStep row and BM_PlanExperts)")
    p.add_argument("--min-time", type=float, default=0.5, help="seconds per benchmark per round")
    p.add_argument("--out", required=True)
    p.add_argument("--smoke", action="store_true")
    a = p.parse_args(argv)
    for b in (a.before, a.after, a.collision):
        if not os.path.exists(b):
            p.error(f"benchmark binary not found: {b}")
    rounds = 1 if a.smoke else a.rounds
    samples: dict = {"before": {}, "after": {}}
    for r in range(rounds):
        # ABBA: the order turns each round, so a steady drift favours neither build.
        for which in (("before", "after") if r % 2 == 0 else ("after", "before")):
            for name, v in env_rows(getattr(a, which), a.smoke, a.filter, a.min_time).items():
                samples[which].setdefault(name, []).append(v)
            print(f"round {r + 1}/{rounds}: {which} done", flush=True)
    rows = []
    for name in samples["after"]:
        before, after = samples["before"].get(name), samples["after"][name]
        row = {"what": name, "after": statistics.median(after), "after_runs": after}
        if before:
            # Each round's own ratio as well: the builds of a round ran back to back, so the
            # median of those ratios cancels a machine whose speed drifts from round to round.
            ratios = sorted(x / y for x, y in zip(after, before))
            row.update(before=statistics.median(before), before_runs=before,
                       speedup=statistics.median(after) / statistics.median(before),
                       round_ratios=ratios, median_round_ratio=statistics.median(ratios))
        rows.append(row)
    batch = []
    filt = "Batch/arms:2/batched:(0|1)/configs:0" if a.smoke else "InCollisionBatch"
    for b in run(a.collision, filt, 0.01 if a.smoke else 0.3):
        m = re.match(r"BM_InCollisionBatch/arms:(\d+)/batched:(\d)/configs:(\d)", b.get("run_name", b["name"]))
        if m:
            batch.append({"arms": int(m[1]), "batched": m[2] == "1",
                          "configurations": ["random", "collision-free", "near-contact"][int(m[3])],
                          "configurations_per_s": b["items_per_second"]})
    pairs = []
    for e in batch:
        if e["batched"]:
            one = next(x for x in batch if not x["batched"] and x["arms"] == e["arms"]
                       and x["configurations"] == e["configurations"])
            pairs.append({"arms": e["arms"], "configurations": e["configurations"],
                          "one_by_one_per_s": one["configurations_per_s"], "batch_per_s": e["configurations_per_s"],
                          "speedup": e["configurations_per_s"] / one["configurations_per_s"]})
    result = {"machine": {**machine(), "threads": 1}, "change": a.change, "rounds": rounds, "env_and_expert": rows,
              "batched_in_collision": pairs}
    write_json(a.out, result)
    for row in rows:
        print(f"  {row['what']:58s} before {row.get('before', float('nan')):12.1f}  after {row['after']:12.1f}"
              f"  {row.get('speedup', float('nan')):.3f}x (median of round ratios "
              f"{row.get('median_round_ratio', float('nan')):.3f}x)")
    for e in pairs:
        print(f"  in_collision batch of 128, {e['arms']} arms, {e['configurations']:14s} {e['speedup']:.2f}x")
    if a.smoke and not (rows and pairs):
        print("smoke run produced no results", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
