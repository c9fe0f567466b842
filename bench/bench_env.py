#!/usr/bin/env python3
"""Env throughput in arm-steps per second, through C++ (bench_env, Google Benchmark) and
through armada.VecEnv, for 1-, 4-, 8- and 10-arm teams on 1 and 2 threads, in one run.

An arm-step is one arm advanced by one action: 12 substeps, each with the collision and reach
checks, plus the arm's observation. Actions are random joint steps, "small" U(-0.1, 0.1) rad
(long episodes) and "large" U(-1, 1) rad (frequent collisions, autoresets included). The
VecEnv figures include the numpy copies of the observations that VecEnv returns. Beside each,
the same VecEnv's C++ core stepped directly, in turn with it (``over_core``: what the Python
layer costs, measured on the same tasks and actions).

Usage: python bench/bench_env.py --binary build/cpp-tests/bench/bench_env --out bench/results/env.json [--smoke]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

import armada

from bench_results import machine, write_json


def cpp_rows(binary: str, smoke: bool, repetitions: int) -> list[dict]:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as tmp:
        raw_path = tmp.name
    cmd = [binary, f"--benchmark_out={raw_path}", "--benchmark_out_format=json"]
    if smoke:
        cmd += ["--benchmark_min_time=0.001", "--benchmark_filter=arms:1/"]
    else:
        cmd += ["--benchmark_min_time=0.5", f"--benchmark_repetitions={repetitions}",
                "--benchmark_report_aggregates_only=true"]
    print("running", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=sys.stderr)
    with open(raw_path) as f:
        raw = json.load(f)
    os.unlink(raw_path)
    rows = []
    for b in raw["benchmarks"]:
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        m = re.match(r"BM_EnvStep/arms:(\d+)/threads:(\d+)/large:(\d)", b.get("run_name", b["name"]))
        if m:
            rows.append({"via": "C++", "arms": int(m[1]), "threads": int(m[2]),
                         "actions": "large" if m[3] == "1" else "small", "arm_steps_per_s": b["arm_steps_per_s"],
                         "reset_fraction": b["reset_fraction"]})
    return rows


def vecenv_rows(smoke: bool, seconds: float) -> list[dict]:
    """VecEnv's rate, and beside it the rate of its C++ core (``VecEnv.core``, the batched env
    that VecEnv wraps) stepped directly from the same process on the same tasks and actions: the
    two in turn, three rounds each, each the best of its rounds, so that their ratio is what the
    Python layer costs, whatever the machine's drift or the tasks' mix."""
    rows = []
    arm_counts = [1] if smoke else [1, 4, 8, 10]
    rounds = 1 if smoke else 3
    for arms in arm_counts:
        tasks = armada.generate_tasks(8 if smoke else 64, arms=arms, seed=2026, threads=2)
        for threads in (1, 2):
            for regime, scale in (("small", 0.1), ("large", 1.0)):
                env = armada.VecEnv(num_envs=16, tasks=tasks, threads=threads)
                rng = np.random.default_rng(3)
                bank = rng.uniform(-scale, scale, (64,) + env.action_space.shape)
                best = {}
                for _ in range(rounds):
                    for via in ("VecEnv", "core"):
                        env.reset(seed=1)
                        steps = arm_steps = resets = 0
                        t0 = time.perf_counter()
                        while time.perf_counter() - t0 < seconds / rounds:
                            if via == "VecEnv":
                                info = env.step(bank[steps % 64])[4]
                                num_arms, episode_steps = info["num_arms"], info["episode_steps"]
                            else:
                                env.core.step(bank[steps % 64])
                                num_arms, episode_steps = env.core.num_arms, env.core.episode_steps
                            steps += 1
                            arm_steps += int(num_arms.sum())
                            resets += int((episode_steps == 0).sum())
                        rate = arm_steps / (time.perf_counter() - t0)
                        if rate > best.get(via, (0.0,))[0]:
                            best[via] = (rate, resets / (16 * steps))
                for via, (rate, reset_fraction) in best.items():
                    rows.append({"via": via if via == "VecEnv" else "C++ core from Python", "arms": arms,
                                 "threads": threads, "actions": regime, "arm_steps_per_s": rate,
                                 "reset_fraction": reset_fraction,
                                 **({"over_core": rate / best["core"][0]} if via == "VecEnv" else {})})
                print(f"  VecEnv {arms:2d} arms {threads} thread(s) {regime:5s} actions: "
                      f"{best['VecEnv'][0] / 1e3:7.1f}k arm-steps/s, its core stepped directly "
                      f"{best['core'][0] / 1e3:7.1f}k ({best['VecEnv'][0] / best['core'][0]:.2f}x)", flush=True)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--binary", default="build/cpp-tests/bench/bench_env")
    p.add_argument("--out", default="bench/results/env.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the pipeline works")
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--seconds", type=float, default=2.0, help="seconds per VecEnv measurement")
    a = p.parse_args(argv)
    if not os.path.exists(a.binary):
        p.error(f"benchmark binary not found: {a.binary} (build with -DARMADA_BUILD_BENCHMARKS=ON)")
    rows = cpp_rows(a.binary, a.smoke, a.repetitions) + vecenv_rows(a.smoke, 0.05 if a.smoke else a.seconds)
    if not rows:
        print("error: no benchmark rows were produced", file=sys.stderr)
        return 1
    for r in rows:
        r["arm_steps_per_s_per_thread"] = r["arm_steps_per_s"] / r["threads"]
    result = {
        "machine": machine(),
        "goal": "arm-steps per second per core >= 50,000 (DESIGN section 4)",
        "num_envs": 16,
        "rows": rows,
        "smoke": a.smoke,
    }
    write_json(a.out, result)
    print(f"\n{'via':20s} {'arms':>4s} {'thr':>3s} {'actions':7s} {'arm-steps/s':>12s} {'per thread':>11s} {'resets':>7s}")
    for r in rows:
        print(f"{r['via']:20s} {r['arms']:4d} {r['threads']:3d} {r['actions']:7s} {r['arm_steps_per_s']:12.0f} "
              f"{r['arm_steps_per_s_per_thread']:11.0f} {r['reset_fraction']:7.3f}")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
