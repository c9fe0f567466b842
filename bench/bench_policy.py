#!/usr/bin/env python3
"""Policy decision time per arm, Eigen (armada.Policy, no libtorch) against the libtorch forward
of the same weights (armada._learn.TorchActor, a packed LSTM), one thread, for teams of 1, 4, 8
and 10 arms in the paper's network size (LSTM 256, MLP 128-64-12) and the 128-unit one.

A team decision is one forward pass over every arm's neighbour sequence (the batch a single
env needs per step); the figure reported is its time divided by the arm count.

Usage: OMP_NUM_THREADS=1 python bench/bench_policy.py --out bench/results/policy.json [--smoke]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import armada

from bench_results import best_of, machine, write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/policy.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    a = p.parse_args(argv)
    try:
        import armada._learn as learn
        learn.set_num_threads(1)
    except ImportError:
        learn = None
        print("armada._learn is not built: libtorch timings are skipped", file=sys.stderr)
    repeats, number = (1, 3) if a.smoke else (7, 200)
    rows = []
    for hidden in ([32] if a.smoke else [256, 128]):
        policy = armada.Policy.random(hidden=hidden, seed=0)
        actor = learn.TorchActor(policy.arrays()) if learn else None
        for arms in ([1, 2] if a.smoke else [1, 4, 8, 10]):
            env = armada.VecEnv(num_envs=1, arms=arms)
            obs, _ = env.reset(seed=1)
            obs, *_ = env.step(np.random.default_rng(0).uniform(-0.3, 0.3, env.action_space.shape))
            seq, length = obs["sequence"][0], obs["length"][0]
            eigen = best_of(lambda: policy.forward(seq, length), repeats, number, np.median)
            row = {"hidden": hidden, "arms": arms, "mean_sequence_length": float(length.mean()),
                   "eigen_us_per_arm": 1e6 * eigen / arms}
            if actor is not None:
                torch_t = best_of(lambda: actor.forward(seq, length), repeats, max(1, number // 10), np.median)
                row["libtorch_us_per_arm"] = 1e6 * torch_t / arms
                row["speedup"] = torch_t / eigen
                row["max_abs_difference"] = float(np.abs(policy.forward(seq, length) - actor.forward(seq, length)).max())
            rows.append(row)
            print(f"  hidden {hidden:3d}, {arms:2d} arms: Eigen {row['eigen_us_per_arm']:7.1f} us/arm"
                  + (f", libtorch {row['libtorch_us_per_arm']:8.1f} us/arm ({row['speedup']:.1f}x)" if actor else ""),
                  flush=True)
    result = {"machine": machine(),
              "threads": 1, "goal": "<= 50 us per arm at 4 arms, >= 10x faster than libtorch (DESIGN section 4)",
              "libtorch": learn.torch_version() if learn else None, "rows": rows, "smoke": a.smoke}
    write_json(a.out, result)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
