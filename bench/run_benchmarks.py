#!/usr/bin/env python3
"""Runs the collision benchmarks and writes a JSON summary.

For each arm count and backend (native: capsules confirmed on the convex polytopes, the
default; capsules alone; exact: Bullet on the polytopes; the capsule model in FCL and Bullet)
it records the median time of one composite check on random configurations (mostly colliding),
collision-free ones (the worst case for early exit) and near-contact ones (exact signed distance
within 1 cm), the share of queries that needed an exact confirmation, plus FK per arm, the
vectorized kinematics of a whole team (1 and 8 arms), and the ratio of each backend's median to
the native one.

Usage: python bench/run_benchmarks.py --binary build/cpp-tests/bench/bench_collision \
           --out bench/results/collision.json [--smoke]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile

from bench_results import write_json

BACKENDS = ["native", "capsules", "exact", "fcl", "bullet"]
CONFIGURATIONS = ["random", "collision-free", "near-contact"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--binary", default="build/cpp-tests/bench/bench_collision")
    p.add_argument("--out", default="bench/results/collision.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the pipeline works")
    p.add_argument("--repetitions", type=int, default=5)
    a = p.parse_args(argv)
    if not os.path.exists(a.binary):
        p.error(f"benchmark binary not found: {a.binary} (build with -DARMADA_BUILD_BENCHMARKS=ON)")
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as tmp:
        raw_path = tmp.name
    cmd = [a.binary, f"--benchmark_out={raw_path}", "--benchmark_out_format=json"]
    if a.smoke:
        cmd += ["--benchmark_min_time=0.001",
                "--benchmark_filter=Forward|TeamKinematics|arms:(1|2)/backend:(0|1|2)/|Batch/arms:2/"]
    else:
        cmd += ["--benchmark_min_time=0.2", f"--benchmark_repetitions={a.repetitions}",
                "--benchmark_report_aggregates_only=true"]
    print("running", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=sys.stderr if a.smoke else None)
    with open(raw_path) as f:
        raw = json.load(f)
    os.unlink(raw_path)

    rows, exact, batch = {}, {}, {}
    fk_ns = None
    team_fk_ns = {}
    for b in raw["benchmarks"]:
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        if b.get("error_occurred"):
            continue
        name = b["run_name"] if "run_name" in b else b["name"]
        t_ns = b["real_time"] * {"ns": 1, "us": 1e3, "ms": 1e6}[b.get("time_unit", "ns")]
        if name.startswith("BM_ForwardKinematics"):
            fk_ns = t_ns
            continue
        m = re.match(r"BM_TeamKinematics/arms:(\d+)", name)
        if m:
            team_fk_ns[int(m[1])] = t_ns
            continue
        m = re.match(r"BM_InCollisionBatch/arms:(\d+)/batched:(\d)/configs:(\d)", name)
        if m:
            # ns per configuration of the 128-configuration batch
            per = t_ns / 128
            batch.setdefault((int(m[1]), int(m[3])), {})["batch" if m[2] == "1" else "one_by_one"] = per
            continue
        m = re.match(r"BM_InCollision/arms:(\d+)/backend:(\d)/configs:(\d)", name)
        if m:
            arms, backend, mode = int(m[1]), BACKENDS[int(m[2])], int(m[3])
            rows.setdefault((arms, mode), {})[backend] = t_ns
            if "exact_fraction" in b:
                exact.setdefault((arms, mode), {})[backend] = b["exact_fraction"]
    summary = {
        "machine": {"cpu": platform.processor() or platform.machine(), "threads": 1,
                    "context": raw.get("context", {})},
        "fk_ns_per_arm": fk_ns,
        # Vectorized kinematics with capsule end points for a whole team (one block of 8 lanes).
        "team_kinematics_ns": {str(k): v for k, v in sorted(team_fk_ns.items())},
        "composite_check": [],
    }
    for (arms, mode), times in sorted(rows.items()):
        entry = {"arms": arms, "configurations": CONFIGURATIONS[mode], "median_ns": times,
                 "exact_fraction": exact.get((arms, mode), {})}
        if "native" in times:
            entry["speedup_vs_native"] = {k: v / times["native"] for k, v in times.items() if k != "native"}
        summary["composite_check"].append(entry)
    # CollisionChecker.in_collision((B, n, 6)): one in_collision_batch call against one query
    # per configuration, native backend, ns per configuration.
    summary["batched_check"] = [
        {"arms": arms, "configurations": CONFIGURATIONS[mode], "ns_per_configuration": t,
         "speedup": t["one_by_one"] / t["batch"] if {"batch", "one_by_one"} <= set(t) else None}
        for (arms, mode), t in sorted(batch.items())]
    write_json(a.out, summary)
    print(f"wrote {a.out}")
    for e in summary["composite_check"]:
        t = e["median_ns"]
        print(f"  {e['arms']:2d} arms {e['configurations']:15s} " +
              "  ".join(f"{k} {v / 1000:8.2f} us" for k, v in t.items()) +
              "  exact confirmations %.1f%%" % (100 * e["exact_fraction"].get("native", float("nan"))) +
              ("  fcl/native %.1fx" % e["speedup_vs_native"]["fcl"] if "fcl" in e.get("speedup_vs_native", {}) else ""))
    for e in summary["batched_check"]:
        t = e["ns_per_configuration"]
        print(f"  batch of 128, {e['arms']:2d} arms {e['configurations']:15s} " +
              "  ".join(f"{k} {v:8.1f} ns" for k, v in t.items()) +
              (f"  {e['speedup']:.2f}x" if e["speedup"] else ""))
    if a.smoke and not (summary["composite_check"] and summary["batched_check"]):
        print("smoke run produced no results", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
