#!/usr/bin/env python3
"""Task generation throughput (tasks per second) by arm count on 1 and 2 threads.

Usage: python bench/bench_tasks.py --out bench/results/tasks.json [--smoke]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import armada

from bench_results import write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/tasks.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    p.add_argument("--num", type=int, default=2000, help="tasks per measurement")
    a = p.parse_args(argv)
    num = 20 if a.smoke else a.num
    arm_counts = [1, 2] if a.smoke else [1, 2, 3, 4, 6, 8, 10]
    rows = []
    for threads in (1, 2):
        for arms in arm_counts:
            n = max(10, num // arms) if arms > 4 else num
            t0 = time.perf_counter()
            armada.generate_tasks(n, arms=arms, seed=123, threads=threads)
            dt = time.perf_counter() - t0
            rows.append({"arms": arms, "threads": threads, "tasks": n, "seconds": dt, "tasks_per_s": n / dt})
            print(f"  {arms:2d} arms  {threads} thread(s)  {n / dt:9.1f} tasks/s", flush=True)
        # The training mix: 1-4 arms, evenly.
        t0 = time.perf_counter()
        armada.generate_tasks(num, arms=(1, 4), seed=123, threads=threads)
        dt = time.perf_counter() - t0
        rows.append({"arms": "1-4", "threads": threads, "tasks": num, "seconds": dt, "tasks_per_s": num / dt,
                     "projected_minutes_for_1M": 1e6 / (num / dt) / 60})
        print(f"  1-4 arms {threads} thread(s)  {num / dt:9.1f} tasks/s  -> 1M tasks in "
              f"{1e6 / (num / dt) / 60:.1f} min", flush=True)
    write_json(a.out, {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()},
                       "results": rows})
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
