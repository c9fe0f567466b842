"""The BiRRT expert (paper section 4.4) and demonstration sets.

- :class:`BiRRT` -- centralized RRT-Connect in a team's composite joint space, backend "native"
  or "ompl" (``ompl::geometric::RRTConnect`` with armada's checker); ``plan(start, goal)`` returns
  a :class:`PlanResult` (success, path (T, n, 6) from exactly start to exactly goal, iterations,
  collision checks, time, path length).
- :func:`path_to_actions` -- env actions that execute a path exactly (see its docstring).
- :func:`plan_experts` -- plans, converts and executes a batch of tasks in C++ on a thread pool,
  returning an :class:`ExpertSet`; ``armada plan-experts`` writes one per task chunk.

ExpertSet files (``.experts``, numpy ``.npz`` archives written atomically) hold one row per task,
keyed by ``task_index`` (its index in the task set): status, success, planning iterations,
collision checks, seconds, path lengths, the execution outcome (executed, reached, collided,
retried, steps), ``waypoint_counts``, and ``waypoints``: every task's decimated path, the one
its actions follow exactly, as rows (sum of waypoint_counts * num_arms, 6) in task order.
Actions are not stored: :meth:`ExpertSet.actions` regenerates them (deterministically).
"""

from __future__ import annotations

import builtins
import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from . import _core
from ._core import BiRRT, BiRRTOptions, ExpertActionOptions, PlanResult  # noqa: F401
from ._core import available_planner_backends, decimate_path, path_to_actions  # noqa: F401
from .tasks import TaskSet

STATUSES = ["solved", "invalid start", "invalid goal", "iteration limit", "time limit"]
_FIELDS = ["task_index", "num_arms", "status", "success", "iterations", "collision_checks", "seconds", "path_length",
           "raw_path_length", "executed", "reached", "collided", "retried", "steps", "waypoint_counts"]
FORMAT_VERSION = 1


class ExpertSet:
    """Expert demonstrations for a set of tasks (one row per task, keyed by task index)."""

    def __init__(self, fields: dict, waypoints: np.ndarray, meta: dict | None = None):
        self.fields = {k: np.asarray(fields[k]) for k in _FIELDS}
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 6)
        self.meta = dict(meta or {})
        rows = self.fields["waypoint_counts"].astype(np.int64) * self.fields["num_arms"].astype(np.int64)
        self._rows = np.concatenate([[0], np.cumsum(rows)])
        if self._rows[-1] != len(self.waypoints):
            raise ValueError(f"expected {self._rows[-1]} waypoint rows, got {len(self.waypoints)}")
        self._by_task = {int(t): i for i, t in enumerate(self.fields["task_index"])}

    def __len__(self) -> int:
        return len(self.fields["task_index"])

    def __getattr__(self, name):
        fields = self.__dict__.get("fields", {})
        if name in fields:
            return fields[name]
        raise AttributeError(name)

    def row_of(self, task_index: int) -> int:
        """The row of a task index (KeyError when the set has no demonstration for it)."""
        return self._by_task[int(task_index)]

    def path(self, task_index: int) -> np.ndarray:
        """The decimated path (W, n, 6) of a task; empty (0, n, 6) when planning failed."""
        i = self.row_of(task_index)
        n = int(self.fields["num_arms"][i])
        return self.waypoints[self._rows[i]:self._rows[i + 1]].reshape(-1, n, 6)

    def actions(self, task_index: int, config=None, max_step: float = 0.5) -> np.ndarray:
        """The env actions (K, n, 6) of a task's demonstration."""
        from .envs import load_env_config
        path = self.path(task_index)
        if len(path) == 0:
            return np.zeros((0, path.shape[1], 6))
        return path_to_actions(path, angle_tolerance=0.0, max_step=max_step, config=load_env_config(config))

    def summary(self) -> dict:
        """Planning and execution rates, timing (median / p95 / mean ms) by arm count."""
        out = {}
        f = self.fields
        for n in np.unique(f["num_arms"]):
            m = f["num_arms"] == n
            ok = m & f["success"]
            t = 1e3 * f["seconds"][m]
            out[int(n)] = {"tasks": int(m.sum()), "planned": int(ok.sum()), "plan_rate": float(ok.sum() / m.sum()),
                           "executed_reached": int((ok & f["reached"]).sum()),
                           "execution_rate": float((ok & f["reached"]).sum() / max(ok.sum(), 1)),
                           "retried": int((m & f["retried"]).sum()),
                           "ms_median": float(np.median(t)), "ms_p95": float(np.quantile(t, 0.95)),
                           "ms_mean": float(t.mean()), "steps_median": float(np.median(f["steps"][ok])) if ok.any() else 0.0}
        return out

    def save(self, path: str) -> None:
        """Writes the set as an .npz archive (atomically: a temporary file, then a rename)."""
        tmp = f"{path}.tmp.{os.getpid()}"
        with open(tmp, "wb") as fh:
            np.savez(fh, waypoints=self.waypoints, meta=np.array(json.dumps({**self.meta, "version": FORMAT_VERSION})),
                     **{k: v for k, v in self.fields.items()})
        os.replace(tmp, path)

    @staticmethod
    def load(path: str) -> "ExpertSet":
        """Reads a file written by :meth:`save`, or every ``*.experts`` file of a directory."""
        p = Path(path)
        if p.is_dir():
            files = sorted(p.glob("*.experts"))
            if not files:
                raise ValueError(f"no .experts files in {path}")
            return ExpertSet.concatenate([ExpertSet.load(str(f)) for f in files])
        try:
            with np.load(str(p), allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.get("version") == FORMAT_VERSION:
                    return ExpertSet({k: z[k] for k in _FIELDS}, z["waypoints"], meta)
        except (OSError, KeyError, json.JSONDecodeError, EOFError, zipfile.BadZipFile, zlib.error,
                UnicodeDecodeError, ValueError, NotImplementedError) as e:  # a damaged zip's odd fields
            raise ValueError(f"{path} is not a readable expert set: {e}") from None
        raise ValueError(f"unsupported expert-set version {meta.get('version')} in {path}")

    @staticmethod
    def concatenate(sets) -> "ExpertSet":
        sets = list(sets)
        fields = {k: np.concatenate([s.fields[k] for s in sets]) for k in _FIELDS}
        return ExpertSet(fields, np.concatenate([s.waypoints for s in sets]), sets[0].meta if sets else {})


def plan_experts(tasks: TaskSet, indices=None, threads: int | None = None, backend: str = "native",
                 max_iterations: int = 4000, resolution: float = 0.05, range: float = 1.0, seed: int = 0,
                 shortcut: bool = False, angle_tolerance: float = 0.01, max_step: float = 0.5, execute: bool = True,
                 retry_resolution: float = 0.01, config=None, progress: bool = False, batch: int = 500,
                 clearance: float = 0.0, attempts: int = 1) -> ExpertSet:
    """Plans the tasks ``indices`` (default: all) of a TaskSet with BiRRT, converts every path to
    env actions and (``execute``) runs them through the env, in C++ on ``threads`` threads.
    Task i is planned with the seed (seed, i), so results do not depend on threads or batches.
    A demonstration whose execution collides is planned once more at ``retry_resolution``.
    With ``clearance`` > 0 (m), paths keep that gap between arms (self pairs and the ground keep
    the exact geometry); a task whose plan with the clearance fails is planned without it.
    With ``attempts`` > 1, each task keeps the shortest solved path of that many BiRRT searches."""
    if not (np.isfinite(clearance) and clearance >= 0):
        raise ValueError(f"expected a finite clearance >= 0 m, got {clearance!r}")
    from .envs import load_env_config
    if backend not in available_planner_backends():
        raise ValueError(f"unknown planner backend {backend!r}: expected one of {available_planner_backends()}")
    indices = np.arange(len(tasks)) if indices is None else np.asarray(indices, dtype=np.uint64)
    opts = BiRRTOptions()
    if int(attempts) < 1:
        raise ValueError(f"expected attempts >= 1, got {attempts!r}")
    opts.max_iterations, opts.resolution, opts.range, opts.seed, opts.shortcut, opts.clearance = (
        int(max_iterations), float(resolution), float(range), int(seed), bool(shortcut), float(clearance))
    opts.attempts = int(attempts)
    act = ExpertActionOptions()
    act.angle_tolerance, act.max_step = float(angle_tolerance), float(max_step)
    cfg = load_env_config(config)
    source = tasks.to_source()
    parts = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(indices), unit="task", desc="plan-experts")
    for start in builtins.range(0, len(indices), batch):  # (`range` is the planner option here)
        keys = indices[start:start + batch]
        raw = _core.plan_experts(source, keys, cfg, backend, opts, act, execute, 0 if threads is None else int(threads),
                                 False, float(retry_resolution))
        raw["status"] = np.array([STATUSES.index(s) for s in raw["status"]], dtype=np.uint8)
        parts.append(ExpertSet({k: raw[k] for k in _FIELDS}, raw["waypoints"]))
        if bar is not None:
            bar.update(len(keys))
    if bar is not None:
        bar.close()
    meta = {"backend": backend, "max_iterations": int(max_iterations), "resolution": float(resolution),
            "range": float(range), "seed": int(seed), "shortcut": bool(shortcut), "angle_tolerance": float(angle_tolerance),
            "max_step": float(max_step), "retry_resolution": float(retry_resolution),
            "clearance": float(clearance), "attempts": int(attempts)}
    if not parts:
        empty = {k: np.zeros(0, np.int64) for k in _FIELDS}
        return ExpertSet(empty, np.zeros((0, 6)), meta)
    out = ExpertSet.concatenate(parts)
    out.meta = meta
    return out


def plan_range(tasks, lo: int, hi: int, options: dict, progress=None) -> ExpertSet:
    """The demonstrations of tasks [lo, hi) of ``tasks`` (:func:`plan_experts` with ``options``),
    planned 500 at a time, ``progress(n)`` called after each: one chunk of ``armada
    plan-experts`` (a Ray task with --ray)."""
    parts = []
    for start in range(lo, hi, 500):
        idx = np.arange(start, min(hi, start + 500))
        parts.append(plan_experts(tasks, idx, **options))
        if progress is not None:
            progress(len(idx))
    chunk = ExpertSet.concatenate(parts)
    chunk.meta = parts[0].meta
    return chunk
