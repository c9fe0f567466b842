"""Multi-arm motion planning tasks (paper section 4.1): generation, storage and loading.

A :class:`TaskSet` holds tasks as flat arrays: per task its arm count, speed and difficulty, and
per arm (tasks concatenated in order) base pose, start, goal, goal_end and target pose.

Binary format (``.tasks`` files), little-endian, version 1::

    magic        8 bytes   b"ARMADATS"
    version      uint32    1
    flags        uint32    bit 0: dynamic targets
    num_tasks    uint64    N
    total_arms   uint64    T = sum of arm counts
    payload:
      arm_counts   uint8[N]
      speed        float64[N]      target speed (m/s), 0 for static tasks
      difficulty   float64[N]
      base_poses   float64[T, 7]   [x, y, z, qx, qy, qz, qw]
      start        float64[T, 6]
      goal         float64[T, 6]
      goal_end     float64[T, 6]   end of the target path (= goal for static tasks)
      target_poses float64[T, 7]   FK of goal
    crc32        uint32    zlib.crc32 of the payload

A file that is truncated, has another magic or version, or fails its checksum raises
ValueError; nothing is loaded silently from a damaged file.
"""

from __future__ import annotations

import json
import os
import pathlib
import struct
import sys
import zlib
from dataclasses import dataclass

import numpy as np

from . import _core

__all__ = ["Task", "TaskSet", "generate_tasks", "DIFFICULTY_BINS", "difficulty_bin"]

MAGIC = b"ARMADATS"
VERSION = 1
_HEADER = struct.Struct("<8sIIQQ")
_ARM_FIELDS = (("base_poses", 7), ("start", 6), ("goal", 6), ("goal_end", 6), ("target_poses", 7))

#: Difficulty bins of the paper's Table 1, plus "extreme" (> 0.5) reported on its own.
DIFFICULTY_BINS = (("easy", 0.0, 0.35), ("medium", 0.35, 0.45), ("hard", 0.45, 0.5), ("extreme", 0.5, 1.0))


def difficulty_bin(d: float) -> str:
    """The bin name of a difficulty: easy [0, .35), medium [.35, .45), hard [.45, .5], extreme (.5, 1]."""
    if d < 0.35:
        return "easy"
    if d < 0.45:
        return "medium"
    if d <= 0.5:
        return "hard"
    return "extreme"


@dataclass
class Task:
    """One task; arrays have one row per arm."""
    base_poses: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    goal_end: np.ndarray
    target_poses: np.ndarray
    speed: float
    difficulty: float
    dynamic: bool

    @property
    def num_arms(self) -> int:
        return len(self.base_poses)



def _unposable(model, bases: np.ndarray, configurations: dict, backend: str):
    """Why a task with these bases cannot be posed (a configuration outside the joint limits or
    colliding under ``backend``), or None."""
    team = _core.Team(bases)
    checker = _core.CollisionChecker(team, backend)
    for name, Q in configurations.items():
        outside = [i for i, q in enumerate(Q) if not (np.all(np.isfinite(q)) and np.all(q >= model.lower)
                                                      and np.all(q <= model.upper))]
        if outside:
            return f"{name} configuration outside the joint limits (arm {', '.join(map(str, outside))})"
        if checker.in_collision(Q):
            arms = np.flatnonzero(checker.colliding_arms(Q)).tolist()
            return (f"{name} configuration collides under the {backend} geometry (arm {', '.join(map(str, arms))}, "
                    f"signed distance {checker.min_distance(Q) * 1000:.1f} mm)")
    return None

class TaskSet:
    """A sequence of tasks backed by flat arrays; supports len, indexing, slicing, iteration."""

    def __init__(self, arm_counts, speed, difficulty, base_poses, start, goal, goal_end, target_poses,
                 dynamic: bool):
        self.arm_counts = np.asarray(arm_counts, dtype=np.uint8)
        self.speed = np.asarray(speed, dtype=np.float64)
        self.difficulty = np.asarray(difficulty, dtype=np.float64)
        self.base_poses = np.asarray(base_poses, dtype=np.float64).reshape(-1, 7)
        self.start = np.asarray(start, dtype=np.float64).reshape(-1, 6)
        self.goal = np.asarray(goal, dtype=np.float64).reshape(-1, 6)
        self.goal_end = np.asarray(goal_end, dtype=np.float64).reshape(-1, 6)
        self.target_poses = np.asarray(target_poses, dtype=np.float64).reshape(-1, 7)
        self.dynamic = bool(dynamic)
        n, total = len(self.arm_counts), int(self.arm_counts.sum(dtype=np.int64))
        if len(self.speed) != n or len(self.difficulty) != n:
            raise ValueError(f"expected {n} speeds and difficulties, got {len(self.speed)} and {len(self.difficulty)}")
        for name, _ in _ARM_FIELDS:
            if len(getattr(self, name)) != total:
                raise ValueError(f"expected {total} rows of {name} (sum of arm counts), got {len(getattr(self, name))}")
        self.offsets = np.concatenate([[0], np.cumsum(self.arm_counts, dtype=np.int64)])

    # -- sequence protocol ----------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.arm_counts)

    def __getitem__(self, index):
        if isinstance(index, slice):
            idx = np.arange(len(self))[index]
            return self.select(idx)
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"expected an int or a slice, got {type(index).__name__}")
        i = int(index)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"task index {index} out of range for {len(self)} tasks")
        a, b = self.offsets[i], self.offsets[i + 1]
        return Task(self.base_poses[a:b], self.start[a:b], self.goal[a:b], self.goal_end[a:b],
                    self.target_poses[a:b], float(self.speed[i]), float(self.difficulty[i]), self.dynamic)

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def select(self, indices) -> "TaskSet":
        """The tasks at the given indices, as a new TaskSet."""
        indices = np.asarray(indices, dtype=np.int64)
        rows = np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in indices]) \
            if len(indices) else np.zeros(0, dtype=np.int64)
        return TaskSet(self.arm_counts[indices], self.speed[indices], self.difficulty[indices],
                       *(getattr(self, name)[rows] for name, _ in _ARM_FIELDS), dynamic=self.dynamic)

    @staticmethod
    def concatenate(sets) -> "TaskSet":
        """One TaskSet from several (all static or all dynamic)."""
        sets = list(sets)
        if not sets:
            raise ValueError("expected at least one TaskSet to concatenate")
        if len({s.dynamic for s in sets}) != 1:
            raise ValueError("cannot concatenate static and dynamic task sets")
        return TaskSet(np.concatenate([s.arm_counts for s in sets]), np.concatenate([s.speed for s in sets]),
                       np.concatenate([s.difficulty for s in sets]),
                       *(np.concatenate([getattr(s, name) for s in sets]) for name, _ in _ARM_FIELDS),
                       dynamic=sets[0].dynamic)

    def swapped(self) -> "TaskSet":
        """The same static tasks run backwards: each arm starts at its goal configuration and
        reaches for the pose of its start (target poses recomputed by forward kinematics). A
        second task distribution from the same layouts (issue 30's "start and goal swapped").
        ValueError for moving targets, whose goal is a path, not a configuration."""
        if self.dynamic:
            raise ValueError("swapped() takes static tasks; a moving target's goal is a path, not a configuration")
        model = _core.ArmModel.ur5()
        targets = np.array([model.ee_pose(q, b) for q, b in zip(self.start, self.base_poses)]).reshape(-1, 7)
        return TaskSet(self.arm_counts, self.speed, self.difficulty, self.base_poses, self.goal, self.start,
                       self.start, targets, dynamic=False)

    def __repr__(self) -> str:
        counts = sorted(set(self.arm_counts.tolist()))
        return f"TaskSet({len(self)} {'dynamic' if self.dynamic else 'static'} tasks, arms {counts})"

    # -- summary --------------------------------------------------------------------------------
    def to_source(self) -> "_core.TaskList":
        """The tasks as a C++ task list for :class:`armada.VecEnv` and the batched env. The list
        views this set's arrays instead of copying them (for 1M tasks about 640 MB it need not
        hold twice), so they must not be changed in place while it lives."""
        if len(self) == 0:
            raise ValueError("expected a non-empty TaskSet")
        return _core.TaskList(self.arm_counts.astype(np.int32), self.speed, self.difficulty, self.base_poses,
                              self.start, self.goal, self.goal_end, self.target_poses)

    def summary(self, bins: int = 20) -> dict:
        """Per arm count: task count, difficulty-bin counts and a difficulty histogram."""
        out = {"num_tasks": len(self), "dynamic": self.dynamic, "by_arm_count": {}}
        edges = np.linspace(0.0, 1.0, bins + 1)
        for n in sorted(set(self.arm_counts.tolist())):
            d = self.difficulty[self.arm_counts == n]
            hist, _ = np.histogram(d, bins=edges)
            out["by_arm_count"][str(n)] = {
                "tasks": int(len(d)),
                "bins": {name: int(sum(difficulty_bin(x) == name for x in d)) for name, _, _ in DIFFICULTY_BINS},
                "histogram_edges": edges.round(4).tolist(),
                "histogram": hist.tolist(),
            }
        return out

    # -- files ----------------------------------------------------------------------------------
    def save(self, path: str) -> None:
        """Writes the binary format described in the module docstring (atomically)."""
        payload = b"".join([self.arm_counts.tobytes(), self.speed.astype("<f8").tobytes(),
                            self.difficulty.astype("<f8").tobytes()] +
                           [getattr(self, name).astype("<f8").tobytes() for name, _ in _ARM_FIELDS])
        header = _HEADER.pack(MAGIC, VERSION, 1 if self.dynamic else 0, len(self), int(self.offsets[-1]))
        tmp = f"{path}.tmp{os.getpid()}"
        with open(tmp, "wb") as f:
            f.write(header)
            f.write(payload)
            f.write(struct.pack("<I", zlib.crc32(payload)))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)

    @staticmethod
    def load(path: str) -> "TaskSet":
        """Loads a ``.tasks`` file, or every chunk of a directory written by ``armada generate-tasks``."""
        if os.path.isdir(path):
            chunks = sorted(f for f in os.listdir(path) if f.endswith(".tasks"))
            if not chunks:
                raise ValueError(f"{path}: no .tasks files in this directory")
            return TaskSet.concatenate(TaskSet.load(os.path.join(path, c)) for c in chunks)
        with open(path, "rb") as f:
            data = f.read()
        if len(data) < _HEADER.size + 4:
            raise ValueError(f"{path}: truncated task file ({len(data)} bytes, header alone is {_HEADER.size})")
        magic, version, flags, n, total = _HEADER.unpack_from(data)
        if magic != MAGIC:
            raise ValueError(f"{path}: not an armada task file (magic {magic!r}, expected {MAGIC!r})")
        if version != VERSION:
            raise ValueError(f"{path}: unsupported task file version {version} (this armada reads {VERSION})")
        expected = n * (1 + 8 + 8) + total * 8 * sum(w for _, w in _ARM_FIELDS)
        payload = data[_HEADER.size:-4]
        if len(payload) != expected:
            raise ValueError(f"{path}: truncated or oversized payload ({len(payload)} bytes, expected {expected})")
        (crc,) = struct.unpack("<I", data[-4:])
        if zlib.crc32(payload) != crc:
            raise ValueError(f"{path}: checksum mismatch, the file is damaged")
        off = 0

        def take(count, dtype, width=1):
            nonlocal off
            size = count * width * np.dtype(dtype).itemsize
            arr = np.frombuffer(payload, dtype=dtype, count=count * width, offset=off)
            off += size
            return arr.reshape(count, width) if width > 1 else arr

        arm_counts = take(n, np.uint8)
        if int(arm_counts.sum(dtype=np.int64)) != total:
            raise ValueError(f"{path}: arm counts sum to {int(arm_counts.sum())}, header says {total}")
        speed, difficulty = take(n, "<f8"), take(n, "<f8")
        arms = [take(total, "<f8", w) for _, w in _ARM_FIELDS]
        return TaskSet(arm_counts.copy(), speed.copy(), difficulty.copy(), *(a.copy() for a in arms),
                       dynamic=bool(flags & 1))

    @staticmethod
    def from_original(path: str, check: bool = True, backend: str = "native", log=None) -> "TaskSet":
        """Imports the original implementation's JSON task files (a file or a directory searched
        recursively for ``*.json``, skipping names with "config", in sorted order).

        With ``check`` (the default) every task's start and goal configurations (and the moving
        targets' end, for dynamic tasks) must be within the joint limits and collision-free
        under ``backend`` ("native": the exact geometry, the original's); tasks that are not are
        skipped with a reason. The result's ``import_report`` holds ``{"files", "imported",
        "skipped": [(file, reason), ...]}``, and a summary line goes to ``log`` (default: print
        to stderr; pass ``False`` for none). Raises ValueError when no task remains.

        Keys: ``base_poses`` and ``target_eff_poses`` as [[x, y, z], [qx, qy, qz, qw]] per arm,
        ``start_config`` and ``goal_config`` (6 joints per arm), optional ``start_goal_config``
        (dynamic tasks: the targets move from FK(start_goal_config) to FK(goal_config)),
        ``difficulty``, ``dynamic_speed``, ``ur5_count``. Dynamic tasks map to goal =
        start_goal_config and goal_end = goal_config, with target_poses recomputed as FK(goal).
        """
        if os.path.isdir(path):
            files = sorted(str(p) for p in pathlib.Path(path).rglob("*.json")
                           if "config" not in p.name)
        else:
            files = [path]
        if not files:
            raise ValueError(f"{path}: no task .json files found")
        model = _core.ArmModel.ur5()
        rows = {name: [] for name, _ in _ARM_FIELDS}
        counts, speeds, difficulties, modes = [], [], [], set()
        skipped = []
        for fn in files:
            d, bases, start, goal, targets, goal_start = _read_original(fn)
            n, dynamic = len(start), goal_start is not None
            modes.add(dynamic)
            if dynamic:
                goal, goal_end = goal_start, goal
                targets = np.array([model.ee_pose(q, b) for q, b in zip(goal, bases)])
            else:
                goal_end = goal
            if check:
                reason = _unposable(model, bases, {"start": start, "goal": goal, "goal_end": goal_end} if dynamic
                                    else {"start": start, "goal": goal}, backend)
                if reason:
                    skipped.append((fn, reason))
                    continue
            for name, arr in (("base_poses", bases), ("start", start), ("goal", goal), ("goal_end", goal_end),
                              ("target_poses", targets)):
                rows[name].append(arr)
            counts.append(n)
            speeds.append(float(d.get("dynamic_speed") or 0.0))
            diff = d.get("difficulty")
            difficulties.append(float(diff) if diff is not None else _core.layout_difficulty(bases))
        if len(modes) > 1:
            raise ValueError(f"{path}: mixes static and dynamic tasks; import them separately")
        message = f"[from_original] {path}: imported {len(counts)} of {len(files)} tasks"
        if skipped:
            message += f", skipped {len(skipped)}: " + "; ".join(f"{os.path.basename(f)}: {r}" for f, r in skipped[:5])
            message += " ..." if len(skipped) > 5 else ""
        if log is None:
            print(message, file=sys.stderr)
        elif log:
            log(message)
        if not counts:
            raise ValueError(f"{path}: no task could be posed ({len(skipped)} skipped; first: {skipped[0][1]})")
        tasks = TaskSet(counts, speeds, difficulties, *(np.concatenate(rows[name]) for name, _ in _ARM_FIELDS),
                        dynamic=modes.pop())
        tasks.import_report = {"files": len(files), "imported": len(counts), "skipped": skipped}
        return tasks

    def to_jsonl(self, path: str) -> None:
        """Writes one JSON object per task (keys as Task's fields)."""
        with open(path, "w") as f:
            for t in self:
                f.write(json.dumps({"num_arms": t.num_arms, "base_poses": t.base_poses.tolist(),
                                    "start": t.start.tolist(), "goal": t.goal.tolist(),
                                    "goal_end": t.goal_end.tolist(), "target_poses": t.target_poses.tolist(),
                                    "speed": t.speed, "difficulty": t.difficulty, "dynamic": t.dynamic}) + "\n")


def _read_original(fn: str):
    """One task file of the original format: (its dict, bases (n, 7), start, goal (n, 6), targets
    (n, 7), the moving targets' start configuration (n, 6) or None for a static task);
    ValueError naming the file where it is not one."""
    try:
        with open(fn) as f:
            d = json.load(f)
        n = len(d["start_config"])
        bases = np.array([list(p[0]) + list(p[1]) for p in d["base_poses"]], dtype=np.float64)
        start = np.array(d["start_config"], dtype=np.float64)
        goal = np.array(d["goal_config"], dtype=np.float64)
        targets = np.array([list(p[0]) + list(p[1]) for p in d["target_eff_poses"]], dtype=np.float64)
        sgc = d.get("start_goal_config")
        goal_start = np.array(sgc, dtype=np.float64).reshape(n, 6) if sgc is not None and \
            all(c is not None for c in sgc) else None
    except (KeyError, TypeError, IndexError, ValueError) as e:
        raise ValueError(f"{fn}: not a task file of the original format ({type(e).__name__}: {e})") from None
    for name, arr, width in (("base_poses", bases, 7), ("start_config", start, 6), ("goal_config", goal, 6),
                             ("target_eff_poses", targets, 7)):
        if arr.shape != (n, width):
            raise ValueError(f"{fn}: expected {name} of shape ({n}, {width}), got {arr.shape}")
    if "ur5_count" in d and int(d["ur5_count"]) != n:
        raise ValueError(f"{fn}: ur5_count {d['ur5_count']} but {n} start configurations")
    return d, bases, start, goal, targets, goal_start


def arm_range(arms) -> tuple[int, int]:
    """Team sizes given as N or (min, max), as (min, max); ValueError outside 1..255."""
    if isinstance(arms, (int, np.integer)):
        lo = hi = int(arms)
    else:
        try:
            lo, hi = (int(a) for a in arms)
        except (TypeError, ValueError):
            raise ValueError(f"expected arms as an int or a (min, max) pair, got {arms!r}") from None
    if lo < 1 or hi < lo:
        raise ValueError(f"expected 1 <= min arms <= max arms, got {lo}..{hi}")
    if hi > 255:
        raise ValueError(f"at most 255 arms per task are supported, got {hi}")
    return lo, hi


_SAMPLER_FIELDS = ("base_step", "min_base_distance", "workspace_radius", "min_speed", "max_speed",
                   "attempts_per_layout", "max_layouts", "difficulty_grid", "ik_iterations", "ik_seed_spread", "layout",
                   "spacing", "rows", "columns", "shared_targets")


def sampler_options(options: "_core.TaskSamplerOptions | None" = None, layout: str | None = None,
                    spacing: float | None = None, rows: int | None = None,
                    columns: int | None = None) -> "_core.TaskSamplerOptions":
    """A copy of ``options`` (None: the defaults) with the layout settings that are not None
    (see :class:`armada.TaskSamplerOptions`). ValueError for a spacing given with the random layout,
    which has none (its bases keep ``min_base_distance`` apart)."""
    out = _core.TaskSamplerOptions()
    for name in _SAMPLER_FIELDS:
        if options is not None:
            setattr(out, name, getattr(options, name))
    if layout is not None:
        out.layout = str(layout)
    if spacing is not None:
        if out.layout == "random":
            raise ValueError("the random layout has no spacing (its bases are drawn by a random walk, at least "
                             "min_base_distance apart); spacing places a workcell's bases: layout line, rows, grid or ring")
        out.spacing = float(spacing)
    if rows is not None:
        out.rows = int(rows)
    if columns is not None:
        out.columns = int(columns)
    return out


def generate_tasks(num: int, arms=(1, 4), mode: str = "static", seed: int = 0, threads: int | None = None,
                   first: int = 0, options: "_core.TaskSamplerOptions | None" = None,
                   progress: bool = False, chunk: int = 2000, *, layout: str | None = None,
                   spacing: float | None = None, rows: int | None = None, columns: int | None = None) -> TaskSet:
    """Samples ``num`` tasks (paper section 4.1) with arm counts cycling over ``arms``.

    Task i depends only on (seed, first + i): the result is bit-identical for any thread count.
    ``mode`` is "static" or "dynamic" (targets moving along FK of goal -> goal_end).

    ``layout`` places the bases: "random" (the default: the paper's random walk) or a workcell,
    "line", "rows" (facing rows), "grid" or "ring", its neighbouring bases ``spacing`` m apart
    (default 0.8), with ``rows`` and ``columns`` where the layout has them
    (:func:`armada.workcell_layout`). A workcell's arms draw their start and target points in the
    space they share with a neighbour. These override the same fields of ``options``.

    ValueError, before any sampling, where the layout cannot hold the arms (spacing below the
    bases' ``min_base_distance``, more arms than rows x columns); RuntimeError when a task cannot
    be sampled within the attempt limits.
    """
    if mode not in ("static", "dynamic"):
        raise ValueError(f"expected mode 'static' or 'dynamic', got {mode!r}")
    if num < 0:
        raise ValueError(f"expected num >= 0, got {num}")
    lo, hi = arm_range(arms)
    threads = 0 if threads is None else int(threads)
    opts = sampler_options(options, layout, spacing, rows, columns)
    for n in range(lo, hi + 1):
        _core.check_layout(n, opts)
    parts = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=num, unit="task", desc="tasks")
    for start in range(0, num, chunk):
        count = min(chunk, num - start)
        raw = _core.sample_tasks(first + start, count, lo, hi, mode == "dynamic", seed, threads, opts)
        bad = np.flatnonzero(~raw["valid"])
        if len(bad):
            where = (f"min base distance {opts.min_base_distance} m" if opts.layout == "random" else
                     f"{opts.layout} layout, spacing {opts.spacing} m")
            raise RuntimeError(f"could not sample task {first + start + bad[0]}: no collision-free configuration "
                               f"found within the attempt limits ({where})")
        parts.append(TaskSet(raw["arm_counts"], raw["speed"], raw["difficulty"], raw["base_poses"], raw["start"],
                             raw["goal"], raw["goal_end"], raw["target_poses"], dynamic=mode == "dynamic"))
        if bar is not None:
            bar.update(count)
    if bar is not None:
        bar.close()
    if not parts:
        return TaskSet(np.zeros(0, np.uint8), [], [], *(np.zeros((0, w)) for _, w in _ARM_FIELDS),
                       dynamic=mode == "dynamic")
    return TaskSet.concatenate(parts)
