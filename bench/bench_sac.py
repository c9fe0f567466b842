#!/usr/bin/env python3
"""SAC update throughput (samples per second) of armada._learn at batch 4096 and 512, for the
paper's network (LSTM 256) and the 128-unit one, on batches of 1-3-arm demonstration
transitions (sequences of up to 3 elements), libtorch on 2 threads.

Usage: OMP_NUM_THREADS=2 python bench/bench_sac.py --out bench/results/sac.json [--smoke]
"""

from __future__ import annotations

import argparse
import sys
import time

import armada
from armada import _core
from armada.bc import collect_demonstrations

from bench_results import machine, write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/sac.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args(argv)
    try:
        import armada._learn as learn
    except ImportError:
        print("armada._learn is not built (libtorch-dev missing): nothing to measure", file=sys.stderr)
        return 0
    learn.set_num_threads(a.threads)
    buf = _core.ReplayBuffer(200_000, seed=0)
    collect_demonstrations(armada.generate_tasks(20 if a.smoke else 300, arms=(1, 3), seed=7), buf, threads=2)
    rows = []
    for hidden in ([16] if a.smoke else [256, 128]):
        options = learn.SacOptions()
        options.hidden = hidden
        sac = learn.Sac(options)
        for batch in ([64] if a.smoke else [4096, 512]):
            sac.update(buf.sample(batch))  # warm-up
            n = 1 if a.smoke else 3
            t0 = time.perf_counter()
            for _ in range(n):
                sac.update(buf.sample(batch))
            dt = (time.perf_counter() - t0) / n
            rows.append({"hidden": hidden, "batch": batch, "seconds_per_update": dt, "samples_per_s": batch / dt})
            print(f"  hidden {hidden:3d}, batch {batch:4d}: {dt:6.2f} s/update, {batch / dt:7.0f} samples/s", flush=True)
    result = {"machine": machine(),
              "threads": a.threads, "libtorch": learn.torch_version(), "rows": rows, "smoke": a.smoke}
    write_json(a.out, result)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
