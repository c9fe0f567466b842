"""Shared by the benchmark scripts: the machine record at the head of their JSON output, and the
write of that output."""

from __future__ import annotations

import json
import os
import platform
import time


def machine() -> dict:
    """Platform, processor and CPU count of this machine."""
    return {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()}


def write_json(path: str, result: dict) -> None:
    """Writes ``result`` as indented JSON to ``path``, creating its directory."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(result, f, indent=2)


def best_of(fn, repeats: int, number: int, reduce=min) -> float:
    """``reduce`` (min, or a median) of ``repeats`` mean times (s) of ``number`` calls of ``fn``,
    after one call to warm up."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(reduce(times))
