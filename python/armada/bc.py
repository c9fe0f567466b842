"""Behaviour cloning from expert demonstrations: the paper's "No RL (BC)" baseline, and a warm
start for SAC.

The loop is thin: demonstrations are planned (:func:`armada.plan_experts`), executed through the
env into a C++ replay buffer (every arm's observation sequence and applied action), and the actor
(libtorch, ``armada._learn``) is fitted to them batch by batch. The result is an
:class:`armada.Policy` (Eigen inference).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import _core
from .tasks import TaskSet


@dataclass
class BCOptions:
    """Options of :func:`train_bc`."""

    hidden: int = 256
    """LSTM hidden units."""
    widths: tuple = (128, 64, 12)
    """MLP widths; the last is the output size (6 means, 6 spreads)."""
    lr: float = 1e-3
    """Adam learning rate."""
    batch: int = 256
    """Transitions per gradient step."""
    updates: int = 2000
    """Gradient steps."""
    buffer: int = 500_000
    """Replay buffer capacity (transitions)."""
    seed: int = 0
    """Seed of the network initialisation and of the batch sampling."""
    threads: int = 2
    """Threads for planning the demonstrations (libtorch keeps its own setting)."""
    dagger_rounds: int = 0
    """Rounds of expert labels for visited states (DAgger, Ross, Gordon, Bagnell, AISTATS 2011)
    after the first ``updates``: each rolls the clone out on ``dagger_tasks`` training tasks,
    plans the expert from ``dagger_states`` states of every failed episode, stores those
    demonstrations, and trains ``dagger_updates`` more steps."""
    dagger_tasks: int = 1000
    """Training tasks rolled out per DAgger round (cycling through the task set)."""
    dagger_states: int = 4
    """Visited states labelled per failed episode."""
    dagger_updates: int = 2000
    """Gradient steps after each DAgger round."""
    dagger_window: int = 0
    """With > 0, half of each failed episode's labelled states come from its last
    ``dagger_window`` steps (where it collided or stalled), the rest from the whole episode."""
    shortcut: bool = False
    """Shortcut the expert's paths before converting them to actions (shorter, more canonical
    demonstrations)."""
    clearance: float = 0.0
    """The expert's paths keep this gap (m) between arms where they can (``armada.plan_experts``),
    room for the clone's small errors; 0: only the exact geometry's."""
    attempts: int = 1
    """BiRRT searches per demonstration: the shortest solved path of this many is kept
    (``BiRRTOptions.attempts``), a more canonical answer for the same start and goal."""
    arm_priority: float = 0.0
    """With ``attempts`` > 1 and > 0, the searches are ranked by a priority-weighted length
    (``BiRRTOptions.arm_priority``): the arms with the farthest to go move most directly and the
    others give way, the same convention for every task; 0: the shortest composite path."""
    dagger_safety: float = 0.0
    """With > 0, the DAgger rollouts run the clone behind a safety filter of this clearance (m;
    :class:`armada.Shielded`), so that the states labelled are those the clone visits where it
    will act behind the filter (its deadlocks among them); 0: the bare clone."""
    features: tuple = ()
    """Input features the network derives from each element (names from
    ``armada.INPUT_FEATURES``; empty: the paper's raw 107 floats)."""
    components: int = 1
    """Gaussians in the action head. 1: the paper's head, cloned by squared error (its mean
    averages the expert's answers where they differ); K > 1: a mixture of K Gaussians fitted by
    likelihood, whose policy acts on its likeliest component's mean, so that two ways around a
    neighbour stay two answers. The last of ``widths`` is then replaced by 13 K."""
    min_variance: float = 1e-4
    """With ``components`` > 1: the least variance of a component (rad^2)."""
    max_variance: float = 0.1
    """With ``components`` > 1: the largest variance of a component (rad^2)."""


def plan_demonstrations(source, keys, config: "_core.EnvConfig", threads: int = 2, shortcut: bool = False,
                        clearance: float = 0.0, attempts: int = 1, *, arm_priority: float = 0.0) -> dict:
    """Plans tasks ``keys`` of a C++ task source with BiRRT (``shortcut``: shortened by random
    shortcutting) and converts the solved paths to env actions (``config``: its tolerances end
    each execution). Planning executes them too, so a demonstration that collides in the env is
    replanned at 0.01 rad. ``clearance`` (m): paths keep that gap between arms where they can;
    ``attempts``: the shortest of that many searches (``arm_priority``: ranked by
    ``BiRRTOptions.arm_priority`` instead). Returns :func:`armada._core.plan_experts`'
    arrays: ``success`` per task, ``actions`` (rows of 6) and ``action_counts`` per task, which
    ``ReplayBuffer.record_demonstrations`` executes into a buffer."""
    keys = np.asarray(keys, dtype=np.uint64)
    opts = _core.BiRRTOptions()
    opts.shortcut, opts.clearance, opts.attempts = bool(shortcut), float(clearance), int(attempts)
    opts.arm_priority = float(arm_priority)
    return _core.plan_experts(source, keys, config, "native", opts, _core.ExpertActionOptions(),
                              True, int(threads), True, 0.01)


def store_demonstrations(source, keys, buffer: "_core.ReplayBuffer", config: "_core.EnvConfig",
                         threads: int = 2, shortcut: bool = False, clearance: float = 0.0,
                         attempts: int = 1, *, arm_priority: float = 0.0) -> tuple[int, int]:
    """Plans tasks ``keys`` of a C++ task source (:func:`plan_demonstrations`) and executes the
    solved ones through the env (``config``: its tolerances end the execution) into ``buffer``.
    Returns (planned, stored)."""
    keys = np.asarray(keys, dtype=np.uint64)
    raw = plan_demonstrations(source, keys, config, threads, shortcut, clearance, attempts, arm_priority=arm_priority)
    stored = buffer.record_demonstrations(source, keys, raw["actions"], raw["action_counts"], config)
    return int(raw["success"].sum()), int(stored)


def collect_demonstrations(tasks: TaskSet, buffer: "_core.ReplayBuffer", threads: int = 2, config=None,
                           progress: bool = False, batch: int = 500, shortcut: bool = False,
                           clearance: float = 0.0, attempts: int = 1, *, arm_priority: float = 0.0) -> dict:
    """Plans every task with BiRRT and executes the solved ones through the env into ``buffer``.
    Returns counts: tasks, planned, reached (executions that reached the targets), transitions."""
    from .envs import load_env_config
    cfg = load_env_config(config)
    source = tasks.to_source()
    planned = reached = 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), unit="task", desc="demonstrations")
    for start in range(0, len(tasks), batch):
        keys = np.arange(start, min(len(tasks), start + batch), dtype=np.uint64)
        p, r = store_demonstrations(source, keys, buffer, cfg, threads, shortcut, clearance, attempts,
                                    arm_priority=arm_priority)
        planned += p
        reached += r
        if bar is not None:
            bar.update(len(keys))
    if bar is not None:
        bar.close()
    return {"tasks": len(tasks), "planned": planned, "reached": reached, "transitions": len(buffer)}


def label_visited_states(policy, tasks: TaskSet, buffer: "_core.ReplayBuffer", states: int = 4, threads: int = 2,
                         config=None, seed: int = 0, window: int = 0, shortcut: bool = False,
                         clearance: float = 0.0, attempts: int = 1, *, arm_priority: float = 0.0) -> dict:
    """One DAgger round: runs ``policy`` on ``tasks`` and, for every failed episode, plans the
    expert from ``states`` configurations it visited (to the task's goal) and stores the
    executed demonstrations in ``buffer``; with ``window`` > 0, half of the states come from the
    episode's last ``window`` steps. Returns counts: episodes, success (of the rollout), states,
    planned, stored."""
    from .episodes import run_episodes
    from .envs import load_env_config
    cfg = load_env_config(config)
    near = states // 2 if window > 0 else 0
    r = run_episodes(policy, tasks, config=cfg, threads=threads, visited=states - near, recent=near,
                     recent_window=max(1, window), seed=seed)
    rows, starts = [], []
    for k in np.flatnonzero(~r["success"]):
        for q in r["visited"][k]:
            rows.append(k)
            starts.append(q)
    out = {"episodes": len(tasks), "success": float(r["success"].mean()), "states": len(rows), "planned": 0,
           "stored": 0}
    if not rows:
        return out
    sub = tasks.select(np.asarray(rows))
    sub.start = np.concatenate([np.asarray(q, dtype=np.float64).reshape(-1, 6) for q in starts])
    planned, stored = store_demonstrations(sub.to_source(), np.arange(len(sub)), buffer, cfg, threads, shortcut,
                                          clearance, attempts, arm_priority=arm_priority)
    out.update(planned=planned, stored=stored)
    return out


def train_bc(tasks: TaskSet, options: BCOptions | None = None, config=None, progress: bool = True,
             log_every: int = 100) -> tuple["_core.Policy", dict]:
    """Behaviour cloning on the demonstrations of ``tasks``, optionally with DAgger rounds (see
    :class:`BCOptions`). Returns the policy and a report: ``loss`` [(update, loss, seconds)],
    ``demonstrations`` (see collect_demonstrations) and ``dagger`` (one dict per round, see
    label_visited_states)."""
    try:
        from . import _learn
    except ImportError as e:
        raise ImportError("behaviour cloning needs armada._learn (build with libtorch-dev installed)") from e
    o = options or BCOptions()
    if not 1 <= int(o.components) <= 64:
        raise ValueError(f"components must be in [1, 64], got {o.components}")
    buffer = _core.ReplayBuffer(o.buffer, seed=o.seed)
    stats = collect_demonstrations(tasks, buffer, threads=o.threads, config=config, progress=progress,
                                   shortcut=o.shortcut, clearance=o.clearance, attempts=o.attempts,
                                   arm_priority=o.arm_priority)
    if len(buffer) == 0:
        raise RuntimeError("no demonstrations: no task was solved")
    widths = list(o.widths)
    if o.components > 1:
        widths[-1] = 13 * int(o.components)
    trainer = _learn.BehaviourCloning(o.hidden, widths, o.lr, o.seed, list(o.features), int(o.components),
                                      float(o.min_variance), float(o.max_variance))
    log, rounds = [], []
    t0 = time.perf_counter()
    total = o.updates + o.dagger_rounds * o.dagger_updates
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit="update", desc="bc")
    u = 0

    def fit(n):
        nonlocal u
        for _ in range(n):
            u += 1
            b = buffer.sample(o.batch)
            loss = trainer.update(b["obs"], b["length"], b["actions"])
            if u % log_every == 0 or u == total:
                log.append((u, loss, time.perf_counter() - t0))
                if bar is not None:
                    bar.set_postfix(loss=f"{loss:.4f}")
            if bar is not None:
                bar.update(1)

    fit(o.updates)
    for r in range(o.dagger_rounds):
        first = (r * o.dagger_tasks) % len(tasks)
        idx = (first + np.arange(min(o.dagger_tasks, len(tasks)))) % len(tasks)
        policy = _core.Policy.from_arrays(trainer.arrays())
        if o.dagger_safety > 0:
            from .safety import Shielded
            policy = Shielded(policy, o.dagger_safety)
        info = label_visited_states(policy, tasks.select(idx), buffer, o.dagger_states, o.threads, config,
                                    seed=o.seed + r, window=o.dagger_window, shortcut=o.shortcut,
                                    clearance=o.clearance, attempts=o.attempts, arm_priority=o.arm_priority)
        info.update(round=r + 1, update=u, transitions=len(buffer), seconds=time.perf_counter() - t0)
        rounds.append(info)
        if bar is not None:
            bar.write(f"dagger round {r + 1}: rollout success {info['success']:.3f}, {info['stored']} of "
                      f"{info['states']} visited states labelled, buffer {len(buffer)}")
        fit(o.dagger_updates)
    if bar is not None:
        bar.close()
    return _core.Policy.from_arrays(trainer.arrays()), {"loss": log, "demonstrations": stats, "dagger": rounds}
