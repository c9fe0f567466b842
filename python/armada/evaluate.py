"""Evaluation of planners on task sets, as the paper's section 5, and its reports.

:func:`evaluate` runs one planner on every task of a test set and returns an
:class:`EvaluationResult`; with ``out`` it works in chunks written atomically to that directory,
so an interrupted evaluation resumes where it stopped. Planners:

- ``"policy"``: a decentralized :class:`armada.Policy`, closed loop through :class:`armada.VecEnv`
  (deterministic unless set to sample: ``Policy.set_sampling``); by default the shipped policies,
  each team driven by the one trained for the nearest team size and run as its training record
  says (sampled at its temperature, behind its safety filter;
  :class:`armada.pretrained.ShippedPolicies`);
- ``"baseline"``: the no-learning :class:`armada.JacobianBaseline`, the same way;
- ``"birrt"``: the centralized BiRRT (4000 iterations, 0.05 rad). Static tasks are planned once
  from start to goal and the plan is executed through the env (C++, one thread per task, tasks
  in parallel); dynamic tasks use :class:`armada.ReplanningBiRRT`, which executes each plan and
  then replans toward where the targets have moved.

Success is the paper's: every arm within 2 cm / 0.1 rad of its target at some step, no collision,
at most 500 steps. ``compute_time`` is the planner's computation per task on one thread: BiRRT's
planning time (summed over replans), or a policy's decision time summed over the episode's steps
(each batched decision's time shared among its envs in proportion to their arm counts).

Result directories hold ``results.csv`` (one row per task: the columns of :data:`FIELDS`),
``summary.json`` (planner, task set, success by arm count) and, while running, ``chunks/``.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from . import _core
from .planner import PlannerSpec
from .tasks import DIFFICULTY_BINS, TaskSet

#: Per-task columns of a result: the task's index in its set, arm count, difficulty and target
#: speed (m/s), then the outcome (success, collided, truncated, steps) and compute_time (s).
FIELDS = ("task_index", "num_arms", "difficulty", "speed", "success", "collided", "truncated", "steps",
          "compute_time")
#: Optional per-task columns, present where the planner ran through the env's observations
#: (not BiRRT's own executions, nor results saved before them): the steps at which a deadlock
#: stood, whether one stood at the episode's end, and whether any arm was held there
#: (:class:`armada.deadlocks.DeadlockWatch`).
DEADLOCK_FIELDS = ("deadlock_steps", "deadlock_at_end", "held_at_end")
PLANNERS = ("policy", "birrt", "baseline")
#: Target speed bands of the paper's Fig. 6 (m/s): slow 1-5, medium 5-10, fast 10-15 cm/s.
SPEED_BANDS = (("slow", 0.0, 0.05), ("medium", 0.05, 0.10), ("fast", 0.10, 1.0))


class EvaluationResult:
    """Per-task outcomes of one planner on one task set (arrays named as :data:`FIELDS`), with
    ``label`` (for tables and legends) and ``dynamic`` (static or dynamic targets)."""

    def __init__(self, records: dict, label: str, dynamic: bool, meta: dict | None = None):
        missing = [f for f in FIELDS if f not in records]
        if missing:
            raise ValueError(f"expected the result columns {missing}")
        self.records = {f: np.asarray(records[f]) for f in FIELDS}
        if all(f in records for f in DEADLOCK_FIELDS):
            self.records.update({f: np.asarray(records[f]) for f in DEADLOCK_FIELDS})
        self.label = label
        self.dynamic = bool(dynamic)
        self.meta = dict(meta or {})

    def __len__(self) -> int:
        return len(self.records["task_index"])

    def __repr__(self) -> str:
        return (f"EvaluationResult({self.label!r}, {len(self)} {'dynamic' if self.dynamic else 'static'} tasks, "
                f"success {self.success_rate():.1%})")

    def success_rate(self, mask=None) -> float:
        """Success over all tasks (or those of a boolean mask); NaN when none."""
        s = self.records["success"] if mask is None else self.records["success"][mask]
        return float(s.mean()) if len(s) else float("nan")

    def arm_counts(self) -> list[int]:
        """The arm counts present, ascending."""
        return sorted(int(n) for n in np.unique(self.records["num_arms"]))

    def by_arms(self) -> dict:
        """Per arm count: tasks, success, collision and time-out rates, the mean and median
        compute time (s), and where the result has them (:data:`DEADLOCK_FIELDS`) the share of
        episodes in which a deadlock stood (``deadlocked``), of those that ended in one
        (``deadlock_at_end``: time-outs that a deadlock ends) and of those that ended with an arm
        held (``held_at_end``)."""
        out = {}
        r = self.records
        for n in self.arm_counts():
            m = r["num_arms"] == n
            out[n] = {"tasks": int(m.sum()), "success": self.success_rate(m), "collided": float(r["collided"][m].mean()),
                      "truncated": float(r["truncated"][m].mean()),
                      "compute_time_mean": float(r["compute_time"][m].mean()),
                      "compute_time_median": float(np.median(r["compute_time"][m]))}
            if "deadlock_steps" in r:
                out[n].update(deadlocked=float((r["deadlock_steps"][m] > 0).mean()),
                              deadlock_at_end=float(r["deadlock_at_end"][m].mean()),
                              held_at_end=float(r["held_at_end"][m].mean()))
        return out

    def bins(self) -> tuple:
        """The column bins of this result's table: difficulty bins (static) or speed bands (dynamic)."""
        return SPEED_BANDS if self.dynamic else DIFFICULTY_BINS

    def bin_mask(self, name: str, lo: float, hi: float) -> np.ndarray:
        """The tasks in bin ``name`` [lo, hi) of :meth:`bins` (the paper's hard bin includes 0.5,
        the extreme bin is open above)."""
        x = self.records["speed"] if self.dynamic else self.records["difficulty"]
        if not self.dynamic and name == "hard":
            return (x >= lo) & (x <= hi)  # the paper's hard bin includes 0.5
        if not self.dynamic and name == "extreme":
            return x > lo
        return (x >= lo) & (x < hi)

    def table(self) -> str:
        """A markdown table of success by arm count: Table 1's easy / medium / hard / average for
        static tasks (the average over every task of that arm count, as the original computed it;
        the extreme bin > 0.5 beside it), Fig. 6's slow / medium / fast for dynamic ones. Each cell
        shows the success rate and the bin's task count."""
        names = [b[0] for b in self.bins()]
        lines = [f"| arms | {' | '.join(names)} | average | compute time (median) |",
                 "|---|" + "---|" * (len(names) + 2)]
        for n in self.arm_counts():
            arm = self.records["num_arms"] == n
            cells = []
            for name, lo, hi in self.bins():
                m = arm & self.bin_mask(name, lo, hi)
                cells.append(f"{100 * self.success_rate(m):.1f}% ({int(m.sum())})" if m.any() else "- (0)")
            t = float(np.median(self.records["compute_time"][arm]))
            cells.append(f"{100 * self.success_rate(arm):.1f}% ({int(arm.sum())})")
            cells.append(format_seconds(t))
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def plot(self, kind: str | None = None, others=(), ax=None):
        """Plots this result (and ``others``) on one axis: ``kind="time"`` (Fig. 5: mean compute
        time per task against arm count, log scale), ``"success"`` (success against arm count) or
        ``"speed"`` (Fig. 6 for dynamic results: success per speed band and arm count). Default:
        "speed" for a dynamic result, else "time". Returns the axis."""
        import matplotlib.pyplot as plt
        kind = kind or ("speed" if self.dynamic else "time")
        if kind not in ("time", "success", "speed"):
            raise ValueError(f"expected kind 'time', 'success' or 'speed', got {kind!r}")
        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        results = [self, *others]
        for res in results:
            arms = res.arm_counts()
            stats = res.by_arms()
            if kind == "time":
                ax.plot(arms, [stats[n]["compute_time_mean"] for n in arms], "o-", label=res.label)
            elif kind == "success":
                ax.plot(arms, [stats[n]["success"] for n in arms], "o-", label=res.label)
            else:
                for name, lo, hi in SPEED_BANDS:
                    rates = [res.success_rate((res.records["num_arms"] == n) & res.bin_mask(name, lo, hi))
                             for n in arms]
                    ax.plot(arms, rates, "o-", label=f"{res.label}: {name}")
        ax.set_xlabel("arms")
        if kind == "time":
            ax.set_yscale("log")
            ax.set_ylabel("computation time per task (s, one thread)")
        else:
            ax.set_ylabel("success rate")
            ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        return ax

    def save(self, out) -> None:
        """Writes results.csv and summary.json into the directory ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        r = self.records
        tmp = out / "results.csv.tmp"
        extra = [f for f in DEADLOCK_FIELDS if f in r]
        with open(tmp, "w") as f:
            f.write(",".join(FIELDS + tuple(extra)) + "\n")
            for i in range(len(self)):
                f.write(f"{int(r['task_index'][i])},{int(r['num_arms'][i])},{r['difficulty'][i]:.17g},"
                        f"{r['speed'][i]:.17g},{int(r['success'][i])},{int(r['collided'][i])},"
                        f"{int(r['truncated'][i])},{int(r['steps'][i])},{r['compute_time'][i]:.9g}"
                        + "".join(f",{int(r[x][i])}" for x in extra) + "\n")
        os.replace(tmp, out / "results.csv")
        summary = {"label": self.label, "dynamic": self.dynamic, "tasks": len(self), "success": self.success_rate(),
                   "by_arms": {str(k): v for k, v in self.by_arms().items()}, **self.meta}
        tmp = out / "summary.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2))
        os.replace(tmp, out / "summary.json")

    @staticmethod
    def load(path) -> "EvaluationResult":
        """Reads a directory written by :meth:`save` (or by :func:`evaluate` with ``out``)."""
        path = Path(path)
        if not (path / "results.csv").exists():
            raise FileNotFoundError(f"{path} holds no results.csv")
        data = np.loadtxt(path / "results.csv", delimiter=",", skiprows=1, ndmin=2)
        summary = json.loads((path / "summary.json").read_text())
        with open(path / "results.csv") as f:
            names = f.readline().strip().split(",")
        missing = [f for f in FIELDS if f not in names]
        if missing:
            raise ValueError(f"{path / 'results.csv'}: expected the columns {missing}")
        cols = {f: data[:, k] for k, f in enumerate(names)}
        for f in ("task_index", "num_arms", "steps", "deadlock_steps"):
            if f in cols:
                cols[f] = cols[f].astype(np.int64)
        for f in ("success", "collided", "truncated", "deadlock_at_end", "held_at_end"):
            if f in cols:
                cols[f] = cols[f].astype(bool)
        meta = {k: v for k, v in summary.items() if k not in ("label", "dynamic", "tasks", "success", "by_arms")}
        return EvaluationResult(cols, summary["label"], summary["dynamic"], meta)


def format_seconds(t: float) -> str:
    """A duration for the tables: "4.21 ms" below a second, else "1.50 s"."""
    return f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"


def _load_tasks(tasks) -> TaskSet:
    if isinstance(tasks, TaskSet):
        return tasks
    if isinstance(tasks, (str, os.PathLike)):
        return TaskSet.load(str(tasks))
    raise TypeError(f"expected a TaskSet or a task file / directory, got {type(tasks).__name__}")


def _make_planner(planner, policy, spec: PlannerSpec | None, dynamic: bool, seed: int):
    """(the object to run, its label, the spec it runs as). ``planner`` a name or an object;
    ``spec`` None runs a given policy or object as it is (a Policy as the spec of its sampling) and
    the shipped policies as their records say."""
    if not isinstance(planner, str):
        label = getattr(planner, "label", type(planner).__name__)
        if spec is None:
            return planner, label, None
        return spec.build(planner, seed=0), label + spec.label(), spec
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}: expected one of {PLANNERS}")
    if planner == "birrt":
        if spec is not None and spec != PlannerSpec():
            raise ValueError("a planner spec (sampling, homing, safety filter) takes a planner that acts on "
                             "observations (a policy, the baseline), not birrt")
        if dynamic:
            from .baselines import ReplanningBiRRT
            return ReplanningBiRRT(seed=seed), "BiRRT (replanning)", None
        return None, "BiRRT", None  # static BiRRT runs in C++ (see _run_chunk)
    if planner == "baseline":
        from .baselines import JacobianBaseline
        runner, label = JacobianBaseline(), "no-learning baseline"
    elif policy is None:
        from .pretrained import ShippedPolicies
        shipped = ShippedPolicies(spec=spec)
        return shipped, shipped.label, spec
    elif isinstance(policy, (str, os.PathLike)):
        runner, label = _core.Policy.load(str(policy)), f"policy ({Path(policy).stem})"
    else:
        runner, label = policy, "policy"
    if spec is None and isinstance(runner, _core.Policy):
        spec = PlannerSpec(temperature=runner.temperature)  # the policy as it is: its sampling
    if spec is None:
        return runner, label, None
    return spec.build(runner, seed=0), label + spec.label(), spec


def _run_chunk(planner, runner, tasks: TaskSet, indices: np.ndarray, threads: int, num_envs: int,
               seed: int) -> dict:
    sub = tasks.select(indices)
    if planner == "birrt" and not tasks.dynamic:
        opts = _core.BiRRTOptions()
        opts.seed = int(seed)
        raw = _core.plan_experts(sub.to_source(), np.arange(len(sub), dtype=np.uint64), _core.EnvConfig(), "native",
                                 opts, _core.ExpertActionOptions(), True, int(threads), False, 0.0)
        success = raw["success"] & raw["reached"] & ~raw["collided"]
        return {"success": success, "collided": raw["success"] & raw["collided"],
                "truncated": raw["success"] & ~raw["reached"] & ~raw["collided"], "steps": raw["steps"],
                "compute_time": raw["seconds"]}
    from .escape import forget
    from .pretrained import innermost
    forget(runner)  # a chunk starts with no memory of the last (Escape)
    sampler = innermost(runner)  # the planner inside the wrappers (Shielded, Homing)
    if hasattr(sampler, "reseed"):  # the shipped policies
        sampler.reseed(int(seed))
    elif isinstance(sampler, _core.Policy) and sampler.temperature > 0:
        # A sampling policy restarts its stream at each chunk's seed: a rerun, a resumed chunk
        # and a Ray worker draw the same components.
        sampler.set_sampling(sampler.temperature, int(seed))
    from .episodes import run_episodes
    r = run_episodes(runner, sub, num_envs=num_envs, threads=threads)
    return {k: r[k] for k in ("success", "collided", "truncated", "steps", "compute_time") + DEADLOCK_FIELDS}


def remote_chunk(planner, arrays, tasks: TaskSet, base_seed: int, spec: dict | None, indices: np.ndarray,
                  threads: int, num_envs: int, seed: int) -> dict:
    """One chunk of an evaluation as a Ray task runs it on a worker: the planner rebuilt there from
    its name, the policy's arrays (None: the shipped policies, or none), the spec
    (:meth:`PlannerSpec.to_dict`; None: as recorded) and the evaluation's seed; the outcomes of
    tasks ``indices`` as :func:`evaluate` records them."""
    policy = _core.Policy.from_arrays(arrays) if arrays is not None else None
    spec = None if spec is None else PlannerSpec.from_dict(spec)
    runner, _, _ = _make_planner(planner, policy, spec, tasks.dynamic, base_seed)
    return _run_chunk(planner, runner, tasks, indices, threads, num_envs, seed)


def _manifest(planner, tasks, ts: TaskSet, spec: PlannerSpec | None, seed: int, shipped=None) -> dict:
    """What an evaluation's result records of how it was made (its summary.json, its manifest);
    ``shipped``: the :class:`armada.pretrained.ShippedPolicies` it runs, if any."""
    meta = {"planner": planner if isinstance(planner, str) else "custom", "tasks_file": str(tasks)
            if isinstance(tasks, (str, os.PathLike)) else None, "num_tasks": len(ts), "seed": int(seed)}
    if spec is not None:
        meta["spec"] = spec.to_dict()
    if shipped is not None:  # how the shipped policies run, so a rerun with others is refused
        from .pretrained import available_policies
        meta["shipped"] = {name: shipped.spec_of(name).to_dict() for name in available_policies()}
    return meta


def evaluate(planner="policy", tasks=None, policy=None, out=None, threads: int = 2, num_envs: int = 16,
             chunk: int = 250, seed: int = 0, label: str | None = None, progress: bool = True,
             ray_address: str | None = None, spec: PlannerSpec | dict | None = None) -> EvaluationResult:
    """Runs ``planner`` ("policy", "birrt", "baseline", or an object with ``act(obs)``) on every
    task of ``tasks`` (a TaskSet or a task file / directory) and returns the result.

    ``policy`` is the policy for "policy" (an :class:`armada.Policy` or a path; default: the
    shipped policies by team size, each run as the spec of its training record). ``spec`` (an
    :class:`armada.PlannerSpec` or its dict) runs the planner as it says: sampling temperature,
    homing, safety filter (:meth:`armada.PlannerSpec.build`; with the shipped policies, instead of
    their recorded specs; ``PlannerSpec()``: the network alone, deterministic); None runs a given
    policy or object as it is. ``threads`` are C++ threads (env stepping, or BiRRT tasks in
    parallel). With ``out``, chunks of ``chunk`` tasks are written to ``out/chunks`` as they
    finish, a rerun skips the chunks already there (after checking that they belong to the same
    evaluation), and the final result is saved to ``out``. With ``ray_address`` (not None: "" for
    Ray's default cluster, or an address; see :mod:`armada.distributed`) the chunks run as Ray
    tasks of ``threads`` CPUs each, the planner rebuilt there from its name, policy and spec; the
    records are those of the local run (compute times aside). A policy that samples its mixture
    components is reseeded at each chunk's seed, so that reruns, resumed chunks and Ray workers
    draw the same."""
    if tasks is None:
        raise ValueError("expected a task set to evaluate")
    ts = _load_tasks(tasks)
    if len(ts) == 0:
        raise ValueError("the task set is empty")
    if chunk < 1 or threads < 1 or num_envs < 1:
        raise ValueError("expected chunk, threads and num_envs >= 1")
    if spec is not None and not isinstance(spec, PlannerSpec):
        spec = PlannerSpec.from_dict(spec)
    runner, default_label, spec = _make_planner(planner, policy, spec, ts.dynamic, seed)
    label = label or default_label
    meta = _manifest(planner, tasks, ts, spec, seed, shipped=runner if planner == "policy" and policy is None else None)
    chunks_dir = None
    if out is not None:
        from .distributed import claim
        claim(out, {**meta, "label": label, "chunk": int(chunk), "dynamic": ts.dynamic,
                    "difficulty_sum": float(ts.difficulty.sum())}, "another evaluation")
        chunks_dir = Path(out) / "chunks"
        chunks_dir.mkdir(exist_ok=True)
    parts = _run_chunks(planner, runner, ts, chunks_dir, chunk, threads, num_envs, seed, label, progress,
                        ray_address, policy, spec)
    # Chunks saved before the deadlock columns existed lack them: then no chunk's are kept.
    records = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if all(k in p for p in parts)}
    records.update(task_index=np.arange(len(ts)), num_arms=ts.arm_counts.astype(np.int64), difficulty=ts.difficulty,
                   speed=ts.speed)
    result = EvaluationResult(records, label, ts.dynamic, meta)
    if out is not None:
        result.save(out)
    return result


def _load_part(path: str) -> dict:
    """The outcomes of an evaluation chunk from its file."""
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path}: damaged evaluation chunk ({e})") from None


def _save_part(part: dict, path: str) -> None:
    """Writes an evaluation chunk's outcomes (atomically)."""
    tmp = path[:-len(".npz")] + f".tmp{os.getpid()}.npz"
    np.savez(tmp, **part)
    os.replace(tmp, path)


def _run_chunks(planner, runner, ts: TaskSet, chunks_dir, chunk: int, threads: int, num_envs: int, seed: int,
                label: str, progress: bool, ray_address, policy, spec: PlannerSpec | None) -> list:
    """Every chunk's outcomes, in order: read from ``chunks_dir`` where written, else run (here or
    on Ray) and written there."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(ts), unit="task", desc=f"evaluate {label}")
    starts = list(range(0, len(ts), chunk))
    sizes = [min(len(ts), start + chunk) - start for start in starts]
    parts = [None] * len(starts)

    def done(c, part, kept):
        parts[c] = part
        if bar is not None:
            bar.update(len(part["success"]))

    from .distributed import run_resumable
    jobs = [(np.arange(start, start + n), threads, num_envs, seed + start) for start, n in zip(starts, sizes)]
    resumable = dict(load=_load_part, save=_save_part, on_result=done, count=lambda part: len(part["success"]))
    if ray_address is None:
        run_resumable(chunks_dir, ".npz", sizes, lambda indices, *rest: _run_chunk(planner, runner, ts, indices, *rest),
                      jobs, **resumable)
    else:
        if not isinstance(planner, str):
            raise ValueError("evaluate on Ray takes a planner name ('policy', 'birrt', 'baseline'), not an object")
        # The policy travels as the arrays of the one loaded here (a path may not exist on the
        # workers' machines), its sampling, homing and filter as the spec.
        from .pretrained import sampling_policy
        arrays = sampling_policy(runner).arrays() if planner == "policy" and policy is not None else None
        run_resumable(chunks_dir, ".npz", sizes, remote_chunk, jobs, ray_address=ray_address, num_cpus=threads,
                      shared=[(0, planner), (1, arrays), (2, ts), (3, seed), (4, None if spec is None else spec.to_dict())],
                      **resumable)
    if bar is not None:
        bar.close()
    return parts
