#!/usr/bin/env python3
"""Memory of a task set's C++ task list (``TaskSet.to_source()``, what ``VecEnv``, training and
evaluation hand to the C++ env): the list views the set's float64 arrays instead of copying them.
Measures, for N tasks of the 1-4 arm mix, the arrays' bytes, the bytes the list holds itself, and
the growth of resident memory when the list is built: from the set's own arrays (a view) and from
float32 copies of them (which the list must convert, as every list did before it viewed arrays).

Usage: python bench/bench_task_memory.py --out bench/results/task_memory.json [--num 1000000] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import armada

from bench_results import machine, write_json

_FIELDS = ("speed", "difficulty", "base_poses", "start", "goal", "goal_end", "target_poses")


def rss() -> int:
    """Resident bytes of this process."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def build(ts: armada.TaskSet, dtype) -> tuple[object, int, float]:
    """A TaskList of ``ts`` whose float arrays are given as ``dtype``; (list, RSS growth, seconds)."""
    arrays = [np.ascontiguousarray(getattr(ts, f), dtype=dtype) for f in _FIELDS]
    before = rss()
    t0 = time.perf_counter()
    source = armada._core.TaskList(ts.arm_counts.astype(np.int32), *arrays)
    dt = time.perf_counter() - t0
    return source, rss() - before, dt


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/task_memory.json")
    p.add_argument("--num", type=int, default=1_000_000, help="tasks of the 1-4 arm mix")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    a = p.parse_args(argv)
    num = 1000 if a.smoke else a.num
    t0 = time.perf_counter()
    ts = armada.generate_tasks(num, arms=(1, 4), seed=0, threads=a.threads)
    print(f"generated {num} tasks in {time.perf_counter() - t0:.1f} s", flush=True)
    array_bytes = sum(getattr(ts, f).nbytes for f in _FIELDS)
    view, view_rss, view_s = build(ts, np.float64)
    # The set's own arrays are viewed: reading a task through the list gives the set's task.
    task = view.tasks(np.array([num // 2], dtype=np.uint64))
    assert np.array_equal(task["start"], ts[num // 2].start)
    del view
    copy, copy_rss, copy_s = build(ts, np.float32)  # the float32 arrays are converted, as before
    del copy
    rows = {"tasks": num, "arm_rows": int(ts.arm_counts.sum()), "array_bytes": array_bytes,
            "view_owned_bytes": int(armada.TaskSet.to_source(ts).owned_bytes),
            "view_rss_growth_bytes": view_rss, "view_seconds": view_s,
            "converted_rss_growth_bytes": copy_rss, "converted_seconds": copy_s}
    for k, v in rows.items():
        print(f"  {k:28s} {v / 1e6:10.2f} MB" if k.endswith("bytes") else f"  {k:28s} {v}", flush=True)
    write_json(a.out, {"benchmark": "TaskList memory", "machine": machine(), "result": rows})
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
