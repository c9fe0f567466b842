"""Distilling a planner into its network: DAgger with the shipped planner as the teacher.

The shipped planner (the network, homing near the target and the team safety filter; see
:class:`armada.PlannerSpec`) succeeds far more often than its network alone, because the filter
and homing change the network's actions. Every part of it decides from the arm's own
observation, so what it does is a function the network can learn. :func:`distill` rolls the
student network out on training tasks (each episode driven by the teacher with a probability
that falls from ``beta`` to 0 over the rounds), labels every arm's observation with the
teacher's action for it, and fits the student to those labels (behaviour cloning, by the
mixture head's likelihood), round after round (DAgger: Ross, Gordon and Bagnell, AISTATS 2011).

    student, report = armada.distill(armada.generate_tasks(12000, arms=(1, 4), seed=1000))

``research/distill.py --tasks 12000 --out DIR`` runs it with checkpoints (``--resume`` continues
a stopped run); docs/results/training/distill.md has its results.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from . import _core
from .batches import mixed_batch
from .tasks import TaskSet


@dataclass
class DistillOptions:
    """Options of :func:`distill`."""

    rounds: int = 8
    """DAgger rounds: each labels one slice of the training tasks, then fits the student."""
    tasks_per_round: int = 1500
    """Training tasks rolled out per round (cycling through the task set)."""
    updates_per_round: int = 3000
    """Gradient steps after each round's labels."""
    batch: int = 256
    """Transitions per gradient step."""
    lr: float = 3e-4
    """Adam learning rate (the student starts from a trained network, so lower than cloning's)."""
    buffer: int = 1_000_000
    """Labelled transitions kept (the oldest are evicted first)."""
    beta: float = 0.5
    """Probability that an episode of the first round is driven by the teacher (falling linearly to
    0 at the last round); the rest are driven by the student, so that the labelled states are
    those the student visits."""
    student_temperature: float = 0.0
    """Temperature the student samples its components at in its rollouts (0: the likeliest, as the
    network alone is evaluated)."""
    num_envs: int = 32
    """Episodes rolled out side by side."""
    seed: int = 0
    """Seed of the teacher's sampling, the drivers' draws and the batches."""
    min_variance: float = 1e-4
    """Least variance of a mixture component (rad^2)."""
    max_variance: float = 0.1
    """Largest variance of a mixture component (rad^2)."""
    filtered_fraction: float = 0.0
    """Share of each batch drawn from the labels where the teacher's filter changed the action
    (kept in a buffer of their own); 0: one buffer, every label drawn alike. The filter acts on
    10-25% of the states, so a fraction above that weights its answers up."""

    def __post_init__(self):
        for name in ("rounds", "tasks_per_round", "updates_per_round", "batch", "buffer", "num_envs"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= float(self.beta) <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {self.beta}")
        if not float(self.lr) > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if not 0.0 <= float(self.filtered_fraction) < 1.0:
            raise ValueError(f"filtered_fraction must be in [0, 1), got {self.filtered_fraction}")
        if float(self.student_temperature) < 0:
            raise ValueError(f"student_temperature must be >= 0, got {self.student_temperature}")

    @classmethod
    def from_dict(cls, data: dict) -> "DistillOptions":
        """Options from a dict of some of them; ValueError names an unknown key."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown distill options {unknown}; expected some of {sorted(known)}")
        return cls(**data)


def label_rollouts(student, teacher, tasks: TaskSet, buffer: "_core.ReplayBuffer", beta: float = 0.0,
                   config=None, num_envs: int = 32, seed: int = 0,
                   filtered: "_core.ReplayBuffer | None" = None) -> dict:
    """Runs every task of ``tasks`` once, each episode driven by ``teacher`` with probability
    ``beta`` and by ``student`` otherwise, and stores every running arm's observation with the
    teacher's action for it in ``buffer``. Both take ``act(obs)`` on :class:`armada.VecEnv`
    observations. Returns counts: episodes, student_episodes, student_success (of the episodes
    the student drove), teacher_success, labels (transitions stored), and where the teacher is a
    :class:`armada.Shielded`, filtered: the share of its arm actions its filter changed. With
    ``filtered`` (a second buffer; the teacher must be a :class:`armada.Shielded`), the labels
    whose action the teacher's filter changed go there instead of ``buffer``."""
    from .envs import VecEnv

    total = len(tasks)
    if total == 0:
        raise ValueError("expected at least one task")
    num_envs = max(1, min(int(num_envs), total))
    if filtered is not None and not hasattr(teacher, "last_changed"):
        raise TypeError(f"a filtered-label buffer needs a Shielded teacher, got {type(teacher).__name__}")
    env = VecEnv(num_envs=num_envs, tasks=tasks, config=config, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=int(seed))
    rng = np.random.default_rng(seed)
    by_teacher = rng.random(total) < beta
    recorded = np.zeros(total, bool)
    success = np.zeros(total, bool)
    fresh = np.zeros(num_envs, bool)
    # The number of each env's episode: the env draws its keys in env order, wrapping round the
    # list, so episode i runs task i % total, and episodes below total are each task's first run,
    # the only ones labelled and recorded.
    episode = np.arange(num_envs)
    started = num_envs
    labels = 0
    counters = (getattr(teacher, "arm_steps", 0), getattr(teacher, "changed", 0))
    while not recorded.all():
        taught = teacher.act(obs)
        own = student.act(obs)
        drive = np.where(by_teacher[episode % total][:, None, None], taught, own)
        length = np.asarray(obs["length"])
        first = ~fresh & (episode < total)
        running = (length > 0) & first[:, None]
        nxt, _, term, trunc, info = env.step(drive)
        for e in np.flatnonzero((term | trunc) & first):
            recorded[episode[e]] = True
            success[episode[e]] = info["success"][e]
        for e in np.flatnonzero(fresh):  # reset by this step
            episode[e] = started
            started += 1
        if filtered is None:
            labels += _store(buffer, obs, taught, running)
        else:
            changed = np.asarray(teacher.last_changed).reshape(running.shape)
            labels += _store(buffer, obs, taught, running & ~changed)
            labels += _store(filtered, obs, taught, running & changed)
        fresh = term | trunc
        obs = nxt
    student_runs = ~by_teacher
    return {"episodes": total, "student_episodes": int(student_runs.sum()),
            "student_success": float(success[student_runs].mean()) if student_runs.any() else float("nan"),
            "teacher_success": float(success[by_teacher].mean()) if by_teacher.any() else float("nan"),
            "labels": int(labels),
            "filtered": (getattr(teacher, "changed", 0) - counters[1])
            / max(1, getattr(teacher, "arm_steps", 0) - counters[0])}


def _store(buffer, obs, actions, mask) -> int:
    """Adds the arm slots of a VecEnv step where ``mask`` holds to ``buffer`` as labels."""
    if not mask.any():
        return 0
    keep = mask.reshape(-1)
    sub = {"sequence": obs["sequence"].reshape(-1, *obs["sequence"].shape[2:])[keep],
           "length": np.asarray(obs["length"]).reshape(-1)[keep]}
    acts = np.asarray(actions, np.float64).reshape(-1, 6)[keep]
    return buffer.add_batch(sub, acts, np.zeros(len(acts)), sub, np.zeros(len(acts), np.uint8))


def distill(tasks: TaskSet, options: DistillOptions | None = None, student=None, teacher=None, config=None,
            out: str | Path | None = None, resume: bool = False, progress: bool = True,
            log_every: int = 100) -> tuple["_core.Policy", dict]:
    """Distils ``teacher`` (default: the shipped planner, :func:`armada.pretrained_planner`) into
    ``student`` (a :class:`armada.Policy` or its arrays; default: the shipped network) on the
    training ``tasks`` (see the module's text and :class:`DistillOptions`).

    With ``out``, each finished round writes ``out/student.armadapl`` and appends its counts to
    ``out/rounds.jsonl``; ``resume`` continues from them (the labels of earlier rounds are
    relabelled by the rounds still to come, not kept). Returns the student and a report:
    ``rounds`` (one dict per round: label_rollouts' counts, update, loss, seconds)."""
    try:
        from . import _learn
    except ImportError as e:
        raise ImportError("distillation needs armada._learn (build with libtorch-dev installed)") from e
    from .pretrained import pretrained_planner, pretrained_policy
    o = options or DistillOptions()
    if len(tasks) == 0:
        raise ValueError("expected training tasks")
    teacher = teacher if teacher is not None else pretrained_planner(seed=o.seed)
    if not hasattr(teacher, "act"):
        raise TypeError(f"expected a teacher with act(observation), got {type(teacher).__name__}")
    rounds = []
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if resume and (out / "student.armadapl").exists():
            student = _core.Policy.load(str(out / "student.armadapl"))
            log = out / "rounds.jsonl"
            rounds = [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []
        (out / "options.json").write_text(json.dumps(asdict(o), indent=1) + "\n")
    if student is None:
        student = pretrained_policy()
    arrays = student.arrays() if isinstance(student, _core.Policy) else dict(student)
    trainer = _learn.BehaviourCloning.from_arrays(arrays, float(o.lr), float(o.min_variance), float(o.max_variance))
    buffer = _core.ReplayBuffer(int(o.buffer), seed=int(o.seed) + len(rounds))
    filtered = _core.ReplayBuffer(int(o.buffer), seed=int(o.seed) + 7919 + len(rounds)) if o.filtered_fraction > 0 else None
    t0 = time.perf_counter()
    spent = rounds[-1]["seconds"] if rounds else 0.0
    u = rounds[-1]["update"] if rounds else 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=o.rounds, initial=len(rounds), unit="round", desc="distill")
    for r in range(len(rounds), o.rounds):
        first = (r * o.tasks_per_round) % len(tasks)
        idx = (first + np.arange(min(o.tasks_per_round, len(tasks)))) % len(tasks)
        policy = _core.Policy.from_arrays(trainer.arrays())
        if o.student_temperature > 0:
            policy.set_sampling(float(o.student_temperature), int(o.seed) + r)
        beta = o.beta * (1.0 - r / (o.rounds - 1)) if o.rounds > 1 else 0.0
        info = label_rollouts(policy, teacher, tasks.select(idx), buffer, beta, config, o.num_envs, o.seed + r,
                              filtered)
        losses = []
        for _ in range(o.updates_per_round):
            b = mixed_batch(buffer, filtered, o.batch, o.filtered_fraction)
            losses.append(trainer.update(b["obs"], b["length"], b["actions"]))
            u += 1
        info.update(round=r + 1, beta=beta, update=u, loss=float(np.mean(losses[-log_every:])),
                    transitions=len(buffer) + (len(filtered) if filtered is not None else 0),
                    seconds=spent + time.perf_counter() - t0)
        rounds.append(info)
        if out is not None:
            _core.Policy.from_arrays(trainer.arrays()).save(str(out / "student.armadapl"))
            with open(out / "rounds.jsonl", "a") as f:
                f.write(json.dumps(info) + "\n")
        if bar is not None:
            bar.write(f"round {r + 1}: student success {info['student_success']:.3f} on its "
                      f"{info['student_episodes']} episodes, {info['labels']} labels "
                      f"(the teacher's filter changed {info['filtered']:.1%}), loss {info['loss']:.3f}")
            bar.update(1)
    if bar is not None:
        bar.close()
    return _core.Policy.from_arrays(trainer.arrays()), {"rounds": rounds}
