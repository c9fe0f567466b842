#!/usr/bin/env python3
"""The exported ONNX model (ONNX Runtime, one thread) against Policy.act: the shipped network on
16 envs of 1, 4 and 10 arms, sampling off, per arm and decision, and the largest difference
between their actions (the export's contract: 1e-5 rad).

Usage: python bench/bench_onnx.py --out bench/results/onnx.json [--smoke]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import armada  # noqa: E402

from bench_results import best_of, machine, write_json  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/onnx.json")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    a = p.parse_args(argv)
    repeats, number = (1, 2) if a.smoke else (5, 20)
    policy = armada.pretrained_policy()
    policy.set_sampling(0.0, 0)
    with tempfile.TemporaryDirectory() as tmp:
        runner = armada.OnnxPolicy(armada.export_onnx(policy, Path(tmp) / "ur5.onnx"), threads=1)
    rows = []
    for arms in ([2] if a.smoke else [1, 4, 10]):
        env = armada.VecEnv(num_envs=a.envs, arms=arms, threads=1)
        obs, _ = env.reset(seed=1)
        active = float((obs["length"] > 0).sum())
        t_policy = best_of(lambda: policy.act(obs), repeats, number)
        t_onnx = best_of(lambda: runner.act(obs), repeats, number)
        diff = float(np.abs(policy.act(obs) - runner.act(obs)).max())
        row = {"arms": arms, "envs": a.envs, "policy_us_per_arm": 1e6 * t_policy / active,
               "onnx_us_per_arm": 1e6 * t_onnx / active, "onnx_over_policy": t_onnx / t_policy, "max_difference": diff}
        rows.append(row)
        print(f"  {arms:2d} arms x {a.envs} envs: Policy.act {row['policy_us_per_arm']:6.1f} us/arm, ONNX Runtime "
              f"{row['onnx_us_per_arm']:6.1f} us/arm ({row['onnx_over_policy']:.2f}x); largest difference {diff:.1e} rad",
              flush=True)
    write_json(a.out, {"machine": machine(), "threads": 1, "policy": "shipped ur5 (LSTM 256, mixture head), sampling off",
                       "rows": rows, "smoke": a.smoke})
    print(f"wrote {a.out}")
    return 0 if all(r["max_difference"] <= 1e-5 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
