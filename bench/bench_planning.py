#!/usr/bin/env python3
"""BiRRT planning time (median, p95) and success within the iteration cap by arm count 1-10,
native and OMPL backends on the same tasks in one run (one thread), plus the demonstration
throughput (plan + convert + execute through the env) on the 1-4-arm training mix.

Usage: python bench/bench_planning.py --out bench/results/planning.json [--smoke]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import armada

from bench_results import machine, write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/planning.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    p.add_argument("--tasks", type=int, default=200, help="tasks per arm count (halved above 4 arms)")
    p.add_argument("--demos", type=int, default=8000, help="tasks of the demonstration-throughput run")
    a = p.parse_args(argv)
    arm_counts = [1, 2] if a.smoke else list(range(1, 11))
    backends = armada.available_planner_backends()
    rows = []
    for n in arm_counts:
        count = 4 if a.smoke else (a.tasks if n <= 4 else a.tasks // 2)
        tasks = armada.generate_tasks(count, arms=n, seed=4242, threads=2)
        for backend in backends:
            times, success, iterations, direct = [], [], [], 0
            for i, t in enumerate(tasks):
                r = armada.BiRRT(armada.Team(t.base_poses), backend=backend, seed=i).plan(t.start, t.goal)
                times.append(r.time)
                success.append(r.success)
                iterations.append(r.iterations)
                direct += r.success and r.iterations == 0
            t_ms = 1e3 * np.array(times)
            solved = np.array(success)
            row = {"arms": n, "backend": backend, "tasks": count, "success_rate": float(solved.mean()),
                   "direct_edge_rate": direct / count, "ms_median": float(np.median(t_ms)),
                   "ms_p95": float(np.quantile(t_ms, 0.95)), "ms_mean": float(t_ms.mean()),
                   "ms_median_solved_by_trees": float(np.median(t_ms[solved & (np.array(iterations) > 0)]))
                   if (solved & (np.array(iterations) > 0)).any() else None}
            rows.append(row)
            print(f"  {n:2d} arms {backend:6s}: success {100 * row['success_rate']:5.1f}%  "
                  f"median {row['ms_median']:7.2f} ms  "
                  f"p95 {row['ms_p95']:7.1f} ms  mean {row['ms_mean']:7.2f} ms", flush=True)

    # Demonstrations: plan + convert + execute, the 1-4-arm training mix, 2 threads.
    num = 40 if a.smoke else a.demos
    mix = armada.generate_tasks(num, arms=(1, 4), seed=99, threads=2)
    t0 = time.perf_counter()
    experts = armada.plan_experts(mix, threads=2)
    dt = time.perf_counter() - t0
    demos = {"tasks": num, "threads": 2, "seconds": dt, "tasks_per_s": num / dt,
             "hours_for_1M": 1e6 / (num / dt) / 3600, "summary": experts.summary()}
    print(f"  demonstrations (1-4 arms, 2 threads): {num / dt:.0f} tasks/s -> {demos['hours_for_1M']:.2f} h for 1M")

    result = {"machine": machine(),
              "options": {"max_iterations": 4000, "resolution": 0.05, "range": 1.0, "threads": 1},
              "goals": "4-arm median <= 10 ms; 1M training demonstrations <= 6 h on 2 cores (DESIGN section 4)",
              "rows": rows, "demonstrations": demos, "smoke": a.smoke}
    write_json(a.out, result)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
