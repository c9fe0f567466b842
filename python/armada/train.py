"""Training the decentralized policy: SAC with expert demonstrations on failed tasks (paper
§4.2-4.4), configured by YAML presets (configs/train/), resumable after any interruption.

The loop is thin Python over C++ kernels: :class:`armada.VecEnv` steps the envs, the Eigen
:class:`armada.Policy` (synchronised with the learner after every update round) picks the
exploratory actions, :class:`armada._core.ReplayBuffer` keeps the transitions, and
``armada._learn.Sac`` runs the updates in libtorch. One round:

1. ``env_steps_per_round`` vector steps with actions ``mean + sqrt(var) * noise``; every arm's
   transition goes to the replay buffer (team reward, per-arm flags, curriculum tolerances).
2. Every failed episode's task (collision or time-out) is queued; when ``expert_batch`` are
   queued, BiRRT plans them from their start and the demonstrations are executed through the env
   and stored (``expert_on_failure``): in the replay buffer (paper) or in a demonstration buffer
   that supplies ``demo_fraction`` of every batch (RLPD, Ball et al. 2023).
3. ``updates_per_round`` SAC updates once the buffer holds ``warmup`` transitions.

Steps 1 and 2 are the rollouts (:mod:`armada.rollouts`): a rollout worker steps the envs and plans
the failed tasks, the learner stores what it returns. On one machine the worker runs in the
learner's process on the learner's env; with ``ray_address`` (``armada train --ray [ADDRESS]
--workers N``) N workers run as Ray actors, collecting the next round while the learner updates.

An optional warm start plans ``prefill_demonstrations`` tasks into the demonstration buffer,
fits the actor to them for ``bc_updates`` steps (behaviour cloning) and lets the critics catch up
for ``critic_warmup_updates`` steps before the actor follows them.

A run directory holds ``config.yaml`` (the resolved options), ``log.csv`` (one row per
``log_every`` updates; TensorBoard events as well when ``tensorboardX`` is installed),
``policy.armadapl`` (the latest actor, for :meth:`armada.Policy.load`), ``best.armadapl`` (the
best evaluated one), ``bc.armadapl`` (the actor at the end of the warm start) and
``profile.json`` (where the wall time went, see :data:`PROFILE_PARTS`) and
``checkpoints/`` (learner, buffers and loop state every ``checkpoint_every`` updates, written to
a fresh directory that a ``latest`` file then points to, so a kill -9 loses at most one
interval).

A run survives the machine too: :func:`export_state` copies its small state (a few MB, to
commit), and resuming from it rebuilds the buffers.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import numbers
import os
import shutil
import signal
import sys
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from .envs import VecEnv, load_env_config
from .envs._common import config_dir
from .planner import PlannerSpec

_SAC_FIELDS = ("hidden", "actor_widths", "critic_widths", "critic_layer_norm", "actor_lr", "critic_lr", "gamma",
               "tau", "alpha", "min_variance", "max_variance", "bc_weight", "bc_normalize_q",
               "features", "components")


#: The flat options that held the planner before ``TrainConfig.planner``: read from older
#: configs (run directories, presets) into the spec; each safety_* one is the filter option named.
_LEGACY_PLANNER = {"safety_lead": "lead", "safety_resolution": "resolution", "safety_yield": "yield_step",
                   "safety_slide": "slide", "safety_yield_progress": "yield_progress"}


def _legacy_planner(data: dict) -> dict:
    """``data`` with the older flat planner options (``eval_temperature``, ``safety`` (the
    clearance, 0: none) and :data:`_LEGACY_PLANNER`) moved into ``planner``."""
    old = [k for k in ("eval_temperature", "safety", *_LEGACY_PLANNER) if k in data]
    if not old:
        return data
    if "planner" in data:
        raise ValueError(f"expected either planner or the older options {old}, not both")
    spec = {"temperature": data.pop("eval_temperature", 0.0)}
    clearance = float(data.pop("safety", 0.0))
    options = {name: data.pop(key) for key, name in _LEGACY_PLANNER.items() if key in data}
    if clearance > 0:
        spec["safety"] = {"clearance": clearance, **options}
    elif any(float(v) > 0 for v in options.values()):
        raise ValueError(f"{sorted(k for k, v in _LEGACY_PLANNER.items() if v in options)} need the safety filter: "
                         "set safety (its clearance, m) > 0 too")
    data["planner"] = spec
    return data


@dataclass
class TrainConfig:
    """Options of :func:`train` (the defaults are the ``paper`` preset, configs/train/paper.yaml)."""

    # -- env ---------------------------------------------------------------------------------
    env: str = "curriculum"
    """Env config: a preset name in configs/env/ or a YAML path (the curriculum preset tightens the
    tolerances as the policy succeeds)."""
    arms: list = field(default_factory=lambda: [1, 4])
    """Arm counts of the training tasks, [min, max] (sampled online)."""
    mode: str = "static"
    """Training targets: "static" or "dynamic"."""
    num_envs: int = 16
    """Envs stepped together."""
    env_threads: int = 1
    """C++ threads stepping the envs."""
    torch_threads: int = 2
    """libtorch intra-op threads of the updates."""
    seed: int = 0
    """Seed of the networks, the env streams, the exploration noise and the buffers."""
    # -- learner (armada._learn.SacOptions) -------------------------------------------------
    hidden: int = 256
    """LSTM hidden units of actor and critics."""
    actor_widths: list = field(default_factory=lambda: [128, 64, 12])
    """Actor MLP widths (the last is 12: 6 means, 6 variance parameters; with ``components`` > 1
    the actor's last layer gets 13 per component instead)."""
    components: int = 1
    """Gaussians in the actor's head: 1, the paper's; K > 1, a mixture (``armada.Policy.components``).
    Cloning then fits the demonstrations' likelihood, SAC takes the expectation of its loss over
    the components, and the rollouts draw a component before the Gaussian noise. Set
    ``min_variance`` to about 1e-4 with it: the likelihood of a 1e-8 variance is too sharp."""
    critic_widths: list = field(default_factory=lambda: [128, 64])
    """Critic hidden MLP widths."""
    critic_layer_norm: bool = False
    """LayerNorm in the critics (RLPD)."""
    actor_lr: float = 5e-4
    """Adam learning rate of the actor (and of behaviour cloning)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critics."""
    gamma: float = 0.99
    """Discount."""
    tau: float = 0.001
    """Polyak factor of the target critics."""
    alpha: float = 0.001
    """Fixed entropy temperature."""
    min_variance: float = 1e-8
    """Smallest policy variance."""
    max_variance: float = 0.1
    """Largest policy variance."""
    bc_weight: float = 0.0
    """Weight of a behaviour-cloning term on demonstration transitions in the actor's loss."""
    bc_normalize_q: bool = False
    """Divide the actor's SAC terms by the batch's mean |Q| (TD3+BC, Fujimoto & Gu 2021), so the
    behaviour-cloning term keeps its weight relative to them as the critics' values grow."""
    features: list = field(default_factory=list)
    """Input features the actor and the critics derive from each observation element (names from
    ``armada.INPUT_FEATURES``; empty: the paper's raw 107 floats)."""
    # -- data --------------------------------------------------------------------------------
    batch: int = 4096
    """Transitions per update."""
    replay: int = 50_000
    """Replay buffer capacity (transitions)."""
    warmup: int = 20_000
    """Transitions collected before the first update."""
    env_steps_per_round: int = 1
    """Vector env steps per round (each gives num_envs x arms transitions)."""
    updates_per_round: int = 1
    """Updates per round."""
    expert_on_failure: bool = True
    """Plan, execute and store the demonstration of every task the policy failed."""
    expert_batch: int = 16
    """Failed tasks planned together."""
    expert_from: str = "start"
    """Where a failed task's demonstration starts: "start" (the task's start, the paper),
    "visited" (a state the failed episode visited, up to expert_rewind steps before it ended, so
    the demonstration covers the states the policy actually reaches), or "both"."""
    expert_shortcut: bool = False
    """Shortcut the expert's paths before they become demonstrations (every demonstration: the
    prefill, on failure, DAgger); shorter, more canonical paths are easier to imitate."""
    expert_clearance: float = 0.0
    """Every demonstration's path keeps this gap (m) between arms, room for the policy's small
    errors; a task whose plan with it fails (arms closer than it at the start or goal) is planned
    without it. 0: only the exact geometry's."""
    expert_attempts: int = 1
    """BiRRT searches per demonstration; the shortest solved path is kept (every demonstration:
    the prefill, on failure, DAgger), a more canonical answer for the same start and goal."""
    expert_rewind: int = 40
    """Steps before a failed episode's end among which the "visited" start is drawn."""
    planner: PlannerSpec = field(default_factory=PlannerSpec)
    """How the policy runs as a planner (:class:`armada.PlannerSpec`: sampling temperature, homing,
    safety filter; in YAML a mapping of its ``to_dict``). Its homing and filter are part of the
    env: the rollouts' actions pass through them before the env steps and the replay buffer keeps
    the actions before them (so the critics learn what they do with them); the evaluations run the
    whole spec (sampled at its temperature: the rollouts explore with the actor's own noise). The
    warm start's DAgger rounds run without it. Default: the empty spec (the network alone); the
    shipped planner: ``planner: ur5`` (the spec of a shipped policy's record)."""
    expert_into: str = "auto"
    """Where the demonstrations planned on failure during SAC go: "replay" (the replay buffer, the
    paper's semantics, also beside a warm-start demonstration buffer), "demonstrations" (the
    demonstration buffer; needs demo_buffer > 0) or "auto" (the demonstration buffer when there is
    one, else the replay buffer)."""
    demo_buffer: int = 0
    """Capacity of a separate demonstration buffer (0: demonstrations go to the replay buffer)."""
    demo_fraction: float = 0.5
    """Share of every batch drawn from the demonstration buffer (when it is separate)."""
    prefill_demonstrations: int = 0
    """Tasks planned into the demonstration buffer before training (needs demo_buffer > 0)."""
    bc_updates: int = 0
    """Behaviour-cloning steps of the actor on the demonstration buffer before SAC."""
    bc_lr: float = 0.0
    """Learning rate of the behaviour-cloning steps (0: actor_lr)."""
    bc_dagger_rounds: int = 0
    """DAgger rounds of the warm start (Ross et al., AISTATS 2011) after its first bc_updates
    steps: each rolls the cloned actor out on bc_dagger_tasks fresh training tasks, plans the
    expert from bc_dagger_states states of every failed episode into the demonstration buffer,
    and clones bc_dagger_updates more steps."""
    bc_dagger_tasks: int = 1000
    """Training tasks rolled out per DAgger round."""
    bc_dagger_states: int = 4
    """Visited states labelled per failed episode of a DAgger round."""
    bc_dagger_updates: int = 2000
    """Behaviour-cloning steps after each DAgger round."""
    critic_warmup_updates: int = 0
    """SAC updates of the critics alone after the warm start."""
    # -- budget and bookkeeping ----------------------------------------------------------------
    total_updates: int = 190_000
    """SAC updates to run (the warm-start steps are not counted)."""
    time_limit: float = 0.0
    """Wall-clock seconds of training, summed over resumes (0: no limit)."""
    log_every: int = 10
    """Updates between log rows."""
    checkpoint_every: int = 200
    """Updates (or warm-start steps) between checkpoints."""
    eval_every: int = 500
    """Updates between evaluations (0: only at the end)."""
    eval_tasks: int = 100
    """Held-out tasks per evaluation, at the final 2 cm / 0.1 rad tolerances (deterministic actions)."""
    eval_config: str = "default"
    """Env config of the evaluation."""
    keep_checkpoints: int = 2
    """Checkpoints kept on disk."""
    checkpoint_demonstrations: bool = True
    """Write the demonstration buffer into every checkpoint. It can be gigabytes (the fast
    preset's is 5 GB), and writing it took 15% of a run's wall time. Without it, a resume
    rebuilds the buffer as on a fresh machine: the warm-start demonstrations are replanned, and
    on-failure and DAgger demonstrations come anew."""

    @classmethod
    def from_yaml(cls, path) -> "TrainConfig":
        """A config from a YAML file or a preset name in configs/train/ ("paper", "fast"). Unknown
        keys raise ValueError naming them."""
        import yaml
        p = Path(path)
        if not p.suffix and not p.exists():
            p = config_dir() / "train" / f"{path}.yaml"
        if not p.exists():
            raise FileNotFoundError(f"expected a training config file or preset name, got {path!r}")
        data = yaml.safe_load(p.read_text()) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{p}: expected a mapping of options")
        return cls.from_dict(data)

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        """A config from a dict of options; unknown keys raise ValueError naming them."""
        data = _legacy_planner(dict(data))
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown training options {unknown}; expected some of {sorted(names)}")
        config = cls(**{k: cls._typed(k, v) for k, v in data.items()})
        config.validate()
        return config

    @classmethod
    def _typed(cls, name: str, value):
        """``value`` as the option's type: numbers from numeric strings (YAML 1.1 reads ``1e-4``
        as a string), ints as floats; ValueError naming the option otherwise."""
        if name == "planner":  # a spec, its dict, or a shipped policy's name (its recorded spec)
            if isinstance(value, str):
                from .pretrained import pretrained_spec
                return pretrained_spec(value)
            return PlannerSpec.from_dict(value)
        default = next(f for f in dataclasses.fields(cls) if f.name == name)
        kind = type(default.default_factory() if default.default is dataclasses.MISSING else default.default)
        if kind is float and not isinstance(value, bool):
            try:
                return float(value)
            except (TypeError, ValueError):
                raise ValueError(f"expected {name} to be a number, got {value!r}") from None
        if kind is int and not isinstance(value, bool):
            if isinstance(value, numbers.Integral):
                return int(value)
            if isinstance(value, str):
                try:
                    return int(value)
                except ValueError:
                    pass
            raise ValueError(f"expected {name} to be an integer, got {value!r}")
        return value

    def replace(self, **changes) -> "TrainConfig":
        """A copy with some options changed (validated)."""
        return TrainConfig.from_dict({**self.to_dict(), **changes})

    def to_dict(self) -> dict:
        """The options as plain data (``planner`` as :meth:`armada.PlannerSpec.to_dict`)."""
        return {f.name: (getattr(self, f.name).to_dict() if f.name == "planner" else copy.deepcopy(getattr(self, f.name)))
                for f in dataclasses.fields(self)}

    def validate(self) -> None:
        """Raises ValueError naming the first option out of range."""
        positive = ("num_envs", "env_threads", "torch_threads", "hidden", "batch", "replay", "env_steps_per_round",
                    "expert_batch", "log_every", "checkpoint_every", "keep_checkpoints")
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"expected {name} >= 1, got {getattr(self, name)}")
        for name in ("warmup", "updates_per_round", "demo_buffer", "prefill_demonstrations", "bc_updates",
                     "bc_dagger_rounds", "bc_dagger_updates", "critic_warmup_updates", "total_updates", "eval_every",
                     "eval_tasks"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"expected {name} >= 0, got {getattr(self, name)}")
        if self.expert_from not in ("start", "visited", "both"):
            raise ValueError(f"expected expert_from 'start', 'visited' or 'both', got {self.expert_from!r}")
        if self.expert_into not in ("auto", "replay", "demonstrations"):
            raise ValueError(f"expected expert_into 'auto', 'replay' or 'demonstrations', got {self.expert_into!r}")
        if self.expert_into == "demonstrations" and not self.demo_buffer:
            raise ValueError("expert_into 'demonstrations' needs a demo_buffer > 0")
        if self.expert_rewind < 1:
            raise ValueError(f"expected expert_rewind >= 1, got {self.expert_rewind}")
        if self.expert_attempts < 1:
            raise ValueError(f"expected expert_attempts >= 1, got {self.expert_attempts}")
        if not (math.isfinite(self.expert_clearance) and self.expert_clearance >= 0):
            raise ValueError(f"expected expert_clearance >= 0 m, got {self.expert_clearance}")
        if not isinstance(self.planner, PlannerSpec):
            raise ValueError(f"expected planner to be a PlannerSpec, got {type(self.planner).__name__}")
        if self.bc_lr < 0:
            raise ValueError(f"expected bc_lr >= 0, got {self.bc_lr}")
        if self.mode not in ("static", "dynamic"):
            raise ValueError(f"expected mode 'static' or 'dynamic', got {self.mode!r}")
        if len(self.arms) != 2 or not 1 <= int(self.arms[0]) <= int(self.arms[1]):
            raise ValueError(f"expected arms [min, max] with 1 <= min <= max, got {self.arms}")
        if not 0.0 <= self.demo_fraction < 1.0:
            raise ValueError(f"expected demo_fraction in [0, 1), got {self.demo_fraction}")
        if (self.prefill_demonstrations or self.bc_updates) and not self.demo_buffer:
            raise ValueError("prefill_demonstrations and bc_updates need a demo_buffer > 0")
        if self.bc_updates and not self.prefill_demonstrations:
            raise ValueError("bc_updates needs prefill_demonstrations > 0")
        if self.bc_dagger_rounds and not self.bc_updates:
            raise ValueError("bc_dagger_rounds needs bc_updates > 0 (DAgger refines a cloned actor)")
        if self.bc_dagger_rounds and (self.bc_dagger_tasks < 1 or self.bc_dagger_states < 1):
            raise ValueError("expected bc_dagger_tasks and bc_dagger_states >= 1")
        if not 0 < self.min_variance < self.max_variance:
            raise ValueError(f"expected 0 < min_variance < max_variance, got {self.min_variance}, {self.max_variance}")
        if self.actor_widths[-1] != 12:
            raise ValueError(f"expected the last actor width 12 (6 means, 6 variances), got {self.actor_widths[-1]}")
        if not 1 <= int(self.components) <= 64:
            raise ValueError(f"expected components in [1, 64], got {self.components}")
        if self.planner.temperature > 0 and self.components < 2:
            raise ValueError("a planner temperature > 0 samples a mixture head's components: set components > 1")
        for name in ("actor_lr", "critic_lr", "tau", "gamma"):
            if not 0 < float(getattr(self, name)) <= 1:
                raise ValueError(f"expected {name} in (0, 1], got {getattr(self, name)}")
        from ._core import INPUT_FEATURES
        unknown = [f for f in self.features if f not in INPUT_FEATURES]
        if unknown:
            raise ValueError(f"unknown input features {unknown}; expected some of {INPUT_FEATURES}")
        if self.alpha < 0 or self.bc_weight < 0 or self.time_limit < 0:
            raise ValueError("expected alpha, bc_weight and time_limit >= 0")

    def sac_options(self):
        """The learner's options (armada._learn.SacOptions)."""
        from . import _learn
        o = _learn.SacOptions()
        for name in _SAC_FIELDS:
            setattr(o, name, getattr(self, name))
        if self.components > 1:
            o.actor_widths = list(self.actor_widths[:-1]) + [13 * int(self.components)]
        o.seed = int(self.seed)
        return o


# Keys of the TaskSamplerSource reserved for the warm-start demonstrations (the envs draw theirs
# from seeded 64-bit streams; these keys sit apart from the evaluation's generate_tasks seed).
_PREFILL_KEY_BASE = 1 << 62
# Keys of the DAgger rounds' training tasks (after the prefill's, far from them).
_DAGGER_KEY_BASE = (1 << 62) + (1 << 40)
_EVAL_SEED = 987_654_321

#: Options a resumed run may change: its budget and the threads it runs on, never what it learns.
RESUMABLE_CHANGES = ("torch_threads", "env_threads", "time_limit", "total_updates", "checkpoint_every",
                     "keep_checkpoints", "checkpoint_demonstrations")

_LOG_FIELDS = ["phase", "updates", "env_steps", "transitions", "episodes", "wall_time", "train_success",
               "train_collision", "curriculum_level", "position_tolerance", "eval_success", "eval_collision",
               "critic_loss", "actor_loss", "bc_loss", "q_mean", "log_prob", "replay", "demonstrations",
               "expert_planned", "expert_stored", "eval_success_1", "eval_success_2", "eval_success_3",
               "eval_success_4"]


class _Log:
    """log.csv (and TensorBoard events when tensorboardX is installed), cut back to a checkpoint's
    row count on resume."""

    def __init__(self, run: Path, keep_rows: int | None):
        self.path = run / "log.csv"
        rows = []
        if keep_rows is not None and self.path.exists():
            with open(self.path, newline="") as f:
                rows = list(csv.DictReader(f))[:keep_rows]
        self.rows = len(rows)
        self.file = open(self.path, "w", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=_LOG_FIELDS)
        self.writer.writeheader()
        self.writer.writerows(rows)
        self.file.flush()
        try:
            from tensorboardX import SummaryWriter
            self.tb = SummaryWriter(str(run / "tensorboard"))
        except ImportError:
            self.tb = None

    def write(self, row: dict) -> None:
        self.writer.writerow({k: row.get(k, "") for k in _LOG_FIELDS})
        self.file.flush()
        self.rows += 1
        if self.tb is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k not in ("updates", "phase"):
                    self.tb.add_scalar(k, v, row["env_steps"])

    def close(self) -> None:
        self.file.close()
        if self.tb is not None:
            self.tb.close()


class Trainer:
    """One training run in a directory (see the module docstring). ``Trainer(config, out)`` starts a
    run (``out`` must not hold one); ``Trainer(None, out, resume=True)`` continues the run in
    ``out`` from its latest checkpoint with its saved config (a config given with resume may
    differ from it only in :data:`RESUMABLE_CHANGES`). :meth:`run` trains until the budget is
    spent and returns the summary."""

    def __init__(self, config: TrainConfig | None, out, resume: bool = False, progress: bool = True,
                 ray_address: str | None = None, workers: int = 1):
        if int(workers) < 1:
            raise ValueError(f"expected workers >= 1, got {workers}")
        if int(workers) > 1 and ray_address is None:
            raise ValueError("more than one rollout worker needs Ray (ray_address, --ray)")
        self.ray_address = ray_address
        self.workers = int(workers)
        try:
            from . import _learn
        except ImportError as e:
            raise ImportError("training needs armada._learn (build with libtorch-dev installed)") from e
        self._learn = _learn
        self.run_dir = Path(out)
        self.progress = progress
        saved = self.run_dir / "config.yaml"
        import yaml
        if resume:
            if not saved.exists():
                raise FileNotFoundError(f"{self.run_dir} holds no run to resume (no config.yaml)")
            stored = TrainConfig.from_yaml(saved)
            if config is not None:
                changed = {k for k, v in config.to_dict().items() if stored.to_dict()[k] != v}
                if changed - set(RESUMABLE_CHANGES):
                    raise ValueError(f"{self.run_dir} was started with another config (differs in "
                                     f"{sorted(changed - set(RESUMABLE_CHANGES))}); resume it without one, or change "
                                     f"only {list(RESUMABLE_CHANGES)}")
                if changed:  # budget and resources only: recorded for the next resume
                    tmp = saved.with_suffix(".yaml.tmp")
                    tmp.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
                    os.replace(tmp, saved)
                stored = config
            config = stored
        else:
            if config is None:
                raise ValueError("expected a TrainConfig for a new run")
            if saved.exists():
                raise FileExistsError(f"{self.run_dir} already holds a run; pass resume=True (--resume) or another out")
            self.run_dir.mkdir(parents=True, exist_ok=True)
            tmp = saved.with_suffix(".yaml.tmp")
            tmp.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
            os.replace(tmp, saved)
        config.validate()
        self.config = c = config
        _learn.set_num_threads(int(c.torch_threads))
        self.sac = _learn.Sac(c.sac_options())
        # A transition holds two sequences of at most arms[1] elements each.
        per = 2 * int(c.arms[1])
        self.replay = _core.ReplayBuffer(c.replay, c.replay * per, seed=c.seed)
        self.demos = _core.ReplayBuffer(c.demo_buffer, c.demo_buffer * per, seed=c.seed + 1) if c.demo_buffer else None
        self.env = VecEnv(num_envs=c.num_envs, config=c.env, arms=tuple(c.arms), mode=c.mode,
                          max_arms=int(c.arms[1]), threads=c.env_threads)
        self.expert_config = load_env_config(c.env)
        self.eval_tasks = None
        self.eval_safety = None  # the evaluations' safety filter (config planner), kept with its checkers
        self._timing = False  # inside a _timed block
        self.state = {"updates": 0, "bc_steps": 0, "dagger_rounds": 0, "critic_warmup_done": 0, "prefilled": False,
                      "env_steps": 0,
                      "transitions": 0, "episodes": 0, "wall_time": 0.0, "curriculum_level": 0, "rounds": 0,
                      "expert_planned": 0, "expert_stored": 0, "expert_tasks": 0, "best_eval": -1.0,
                      "log_rows": 0, "outcomes": [], "pending_failures": [], "pending_visited": [], "resumes": 0,
                      "rng": None,
                      "profile": {k: 0.0 for k in PROFILE_PARTS},
                      "replay_rng": None, "demo_rng": None, "last": {}, "workers": [], "worker_restarts": 0,
                      "worker_profile": {}}
        if resume:
            self._load_checkpoint()
        if not self.state["workers"] and (self.state["rng"] is not None or self.state["pending_failures"]
                                          or self.state["pending_visited"]):
            # A checkpoint of the loop before rollout workers: its stream and queues are worker 0's.
            self.state["workers"] = [{"rng": self.state["rng"], "pending_failures": self.state["pending_failures"],
                                      "pending_visited": self.state["pending_visited"], "level": None}]
            self.state["pending_failures"], self.state["pending_visited"] = [], []
        self.rollouts = None
        self.outcomes = deque(self.state["outcomes"], maxlen=100)  # 1 success, 0 time-out, -1 collision
        self.log = _Log(self.run_dir, self.state["log_rows"] if resume else None)
        self._arrays = self.sac.actor_arrays()
        self.policy = _core.Policy.from_arrays(self._arrays)

    @contextmanager
    def _timed(self, part: str):
        """Adds the block's wall time to state["profile"][part]. A timed block inside another
        (the policy synchronisation of a DAgger round) counts for the outer one only, so the
        parts never overlap."""
        if self._timing:
            yield
            return
        self._timing = True
        t = time.perf_counter()
        try:
            yield
        finally:
            self._timing = False
            prof = self.state.setdefault("profile", {})
            prof[part] = prof.get(part, 0.0) + time.perf_counter() - t

    def profile(self) -> dict:
        """The wall time by part (PROFILE_PARTS, seconds and share) and the Python loop's rest."""
        prof = dict(self.state.get("profile", {}))
        wall = float(self.state["wall_time"])
        prof["python"] = max(0.0, wall - sum(prof.values()))
        return {k: {"seconds": round(v, 4), "share": round(v / wall, 4) if wall else 0.0} for k, v in prof.items()}

    # -- checkpoints ----------------------------------------------------------------------------
    def _checkpoints(self) -> Path:
        return self.run_dir / "checkpoints"

    def save_checkpoint(self) -> Path:
        """Writes the learner, buffers and loop state to a new checkpoint directory, then points
        ``latest`` at it (atomically) and removes the oldest beyond keep_checkpoints."""
        root = self._checkpoints()
        root.mkdir(exist_ok=True)
        name = f"ckpt-{self.state['updates']:09d}-{self.state['bc_steps']:07d}-{self.state['rounds']:09d}"
        tmp = root / (name + ".tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        self.sac.save(str(tmp / "sac.pt"))
        self.replay.save(str(tmp / "replay.bin"))
        if self.demos is not None and self.config.checkpoint_demonstrations:
            self.demos.save(str(tmp / "demos.bin"))
        self.state["outcomes"] = list(self.outcomes)
        if self.rollouts is not None:
            self.state["workers"] = list(self.rollouts.states)
        self.state["replay_rng"] = self.replay.rng_state
        self.state["demo_rng"] = self.demos.rng_state if self.demos is not None else None
        self.state["curriculum_level"] = self.env.curriculum_level or 0
        self.state["log_rows"] = self.log.rows
        (tmp / "state.json").write_text(json.dumps(self.state))
        final = root / name
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        latest_tmp = root / "latest.tmp"
        latest_tmp.write_text(name)
        os.replace(latest_tmp, root / "latest")
        kept = sorted(p for p in root.iterdir() if p.is_dir() and p.name.startswith("ckpt-") and p.suffix != ".tmp")
        for old in kept[:-self.config.keep_checkpoints]:
            if old.name != name:
                shutil.rmtree(old, ignore_errors=True)
        return final

    def _load_checkpoint(self) -> None:
        latest = self._checkpoints() / "latest"
        if not latest.exists():
            return  # interrupted before the first checkpoint: start over in the same directory
        ckpt = self._checkpoints() / latest.read_text().strip()
        self.state.update(json.loads((ckpt / "state.json").read_text()))
        self.sac.load(str(ckpt / "sac.pt"))
        # The buffers are bulk data: a checkpoint carried to a fresh machine without them (see
        # export_state) rebuilds them. The warm-start demonstrations are replanned from their
        # keys; the replay buffer refills from new rollouts (warmup transitions before the next
        # update); on-failure and DAgger demonstrations come anew from the policy's failures.
        rebuilt = False
        if (ckpt / "replay.bin").exists():
            self.replay.load(str(ckpt / "replay.bin"))
            self.replay.rng_state = self.state["replay_rng"]
        else:
            rebuilt = True
        if self.demos is not None:
            if (ckpt / "demos.bin").exists():
                self.demos.load(str(ckpt / "demos.bin"))
                self.demos.rng_state = self.state["demo_rng"]
            else:
                rebuilt = True
                self.state["prefilled"] = False
        if rebuilt:
            self.state["rebuilt_buffers"] = self.state.get("rebuilt_buffers", 0) + 1
        if self.env.curriculum_level is not None:
            self.env.core.set_curriculum_level(int(self.state["curriculum_level"]))
        self.state["resumes"] += 1

    # -- demonstrations ----------------------------------------------------------------------------
    def _store_demonstrations(self, keys, buffer, tolerances=None, source=None) -> tuple[int, int]:
        """Plans tasks ``keys`` of ``source`` (default: the env's task source) and executes the
        solved ones into ``buffer`` at ``tolerances`` (position, orientation; default: the
        curriculum's in force, so an execution ends, and is rewarded, as the env's episode would).
        Returns (planned, stored)."""
        from .bc import store_demonstrations
        source = self.env.tasks if source is None else source
        cfg = self.expert_config
        if tolerances is None:
            tolerances = (self.env.core.position_tolerance, self.env.core.orientation_tolerance)
        cfg.position_tolerance, cfg.orientation_tolerance = float(tolerances[0]), float(tolerances[1])
        planned, stored = store_demonstrations(source, keys, buffer, cfg, self.config.env_threads,
                                               self.config.expert_shortcut, self.config.expert_clearance,
                                               self.config.expert_attempts)
        self.state["expert_tasks"] += len(keys)
        self.state["expert_planned"] += planned
        self.state["expert_stored"] += stored
        return planned, stored

    def _task_set(self, keys):
        """The env's training tasks ``keys`` as a TaskSet."""
        from .rollouts import task_set_of
        return task_set_of(self.env.tasks, keys, dynamic=self.config.mode == "dynamic")

    def _record_planned(self, planned: dict, buffer) -> None:
        """Executes a batch of demonstrations a rollout worker planned (see
        :meth:`armada.rollouts.RolloutWorker.collect`) into ``buffer`` at the tolerances it planned
        them at."""
        from .rollouts import planned_source
        keys = planned["keys"]
        source, record_keys = planned_source(self.env.tasks, keys, planned["starts"], self.config.mode == "dynamic")
        cfg = self.expert_config
        cfg.position_tolerance, cfg.orientation_tolerance = planned["tolerances"]
        stored = buffer.record_demonstrations(source, record_keys, planned["actions"], planned["action_counts"], cfg)
        self.state["expert_tasks"] += len(keys)
        self.state["expert_planned"] += int(planned["planned"])
        self.state["expert_stored"] += int(stored)

    def judged_config(self) -> "_core.EnvConfig":
        """The env config of the warm start's rollouts and demonstrations: the training env's
        rewards (what the critics learn from) at the evaluation's tolerances, without the
        curriculum."""
        final, judged = load_env_config(self.config.env), load_env_config(self.config.eval_config)
        final.position_tolerance, final.orientation_tolerance = judged.position_tolerance, judged.orientation_tolerance
        curriculum = final.curriculum
        curriculum.enabled = False
        final.curriculum = curriculum
        return final

    def _dagger_round(self) -> dict:
        """One DAgger round of the warm start (see bc_dagger_rounds): the current actor's failures
        on fresh training tasks, labelled by the expert from the states they visited, into the
        demonstration buffer at the evaluation's tolerances."""
        from .bc import label_visited_states
        c, s = self.config, self.state
        keys = _DAGGER_KEY_BASE + s["dagger_rounds"] * c.bc_dagger_tasks + np.arange(c.bc_dagger_tasks, dtype=np.uint64)
        self._sync_policy()
        final = self.judged_config()
        info = label_visited_states(self.policy, self._task_set(keys), self.demos, c.bc_dagger_states,
                                    c.env_threads, config=final, seed=c.seed + s["dagger_rounds"],
                                    shortcut=c.expert_shortcut, clearance=c.expert_clearance,
                                    attempts=c.expert_attempts)
        s["expert_tasks"] += info["states"]
        s["expert_planned"] += info["planned"]
        s["expert_stored"] += info["stored"]
        s["dagger_rounds"] += 1
        return info

    def _prefill(self) -> None:
        """Plans the warm-start demonstrations into the demonstration buffer at the evaluation's
        tolerances: executions then run to the final precision, which behaviour cloning learns
        (at the curriculum's loose first levels they would stop 10 cm short)."""
        c = self.config
        final = load_env_config(c.eval_config)
        tolerances = (final.position_tolerance, final.orientation_tolerance)
        bar = self._bar(c.prefill_demonstrations, "demonstrations", "task")
        for start in range(0, c.prefill_demonstrations, 500):
            n = min(500, c.prefill_demonstrations - start)
            self._store_demonstrations(_PREFILL_KEY_BASE + np.arange(start, start + n, dtype=np.uint64), self.demos,
                                       tolerances)
            if bar is not None:
                bar.update(n)
        if bar is not None:
            bar.close()
        self.state["prefilled"] = True

    # -- the loop ---------------------------------------------------------------------------------
    def _bar(self, total, desc, unit):
        if not self.progress:
            return None
        from tqdm import tqdm
        return tqdm(total=total, desc=desc, unit=unit)

    def _batch(self) -> dict:
        """A training batch: demo_fraction of it from the demonstration buffer when it is separate
        and holds data, the rest from the replay buffer; a "demonstration" flag per row."""
        c = self.config
        n_demo = int(round(c.batch * c.demo_fraction)) if self.demos is not None and len(self.demos) else 0
        if n_demo == 0:
            b = self.replay.sample(c.batch)
            b["demonstration"] = np.zeros(c.batch, np.float32)
            return b
        parts = [self.demos.sample(n_demo), self.replay.sample(c.batch - n_demo)]
        S = max(p["obs"].shape[1] for p in parts)
        out = {}
        for key in parts[0]:
            arrays = [p[key] for p in parts]
            if key in ("obs", "next_obs"):
                arrays = [np.pad(a, ((0, 0), (0, S - a.shape[1]), (0, 0))) for a in arrays]
            out[key] = np.concatenate(arrays)
        out["demonstration"] = np.concatenate([np.ones(n_demo, np.float32), np.zeros(c.batch - n_demo, np.float32)])
        return out

    def _rollouts(self, env_seed: int):
        """The rollout group of this run: one worker on the learner's env, or Ray actors."""
        from .rollouts import LocalRollouts, RayRollouts, RolloutWorker
        states = list(self.state.get("workers") or [])
        if self.ray_address is None:
            return LocalRollouts(RolloutWorker(self.config, 0, env_seed, states[0] if states else None, env=self.env),
                                 states)
        group = RayRollouts(self.config, self.workers, self.ray_address, env_seed, states,
                            num_cpus=self.config.env_threads, log=self._message)
        self._message(f"{self.workers} rollout worker(s) on Ray, on {len(set(group.nodes))} node(s)")
        return group

    def _message(self, text: str) -> None:
        if self.progress:
            from tqdm import tqdm
            tqdm.write(text)

    def _collect(self) -> None:
        """One round's rollouts (env_steps_per_round vector steps of every worker): transitions into
        the replay buffer, the demonstrations the workers planned into the demonstration buffer."""
        c, s = self.config, self.state
        level = self.env.curriculum_level
        if self.rollouts.remote:
            with self._timed("rollouts"):
                results = self.rollouts.collect(c.env_steps_per_round, arrays_fn=lambda: self._arrays, level=level)
            s["worker_restarts"] = self.rollouts.restarts
        else:
            results = self.rollouts.collect(c.env_steps_per_round, self.policy, level=level)
        buffer = self.replay if c.expert_into == "replay" or self.demos is None else self.demos
        for r in results:
            profile = s["profile"] if not self.rollouts.remote else s.setdefault("worker_profile", {})
            for part, seconds in r["profile"].items():
                profile[part] = profile.get(part, 0.0) + seconds
            with self._timed("buffer"):
                added = self.replay.add_batch({"sequence": r["obs"], "length": r["length"]}, r["actions"],
                                              r["rewards"], {"sequence": r["next_obs"], "length": r["next_length"]},
                                              r["terminal"])
            s["transitions"] += int(added)
            s["env_steps"] += int(r["env_steps"])
            s["episodes"] += len(r["outcomes"])
            self.outcomes.extend(r["outcomes"])
            for planned in r["demonstrations"]:
                with self._timed("expert"):
                    self._record_planned(planned, buffer)
            if self.rollouts.remote and r["level"] is not None and r["level"] > (self.env.curriculum_level or 0):
                self.env.core.set_curriculum_level(int(r["level"]))  # the team's level: the highest reached

    def evaluate(self) -> dict:
        """Success and collision rates of the current actor's mean on the held-out tasks at the
        final tolerances."""
        with self._timed("eval"):
            return self._evaluate()

    def _evaluate(self) -> dict:
        from .baselines import run_episodes
        from .tasks import generate_tasks
        c = self.config
        if self.eval_tasks is None:
            self.eval_tasks = generate_tasks(c.eval_tasks, arms=tuple(c.arms), mode=c.mode, seed=_EVAL_SEED)
        # A mixture head's sampling is set by the spec: on a copy, so that the rollouts' and
        # DAgger's policy keeps its own. The held-out teams' filter checkers are built once.
        policy = self.policy
        if policy.components > 1:
            policy = _core.Policy.from_arrays(policy.arrays())
        if self.eval_safety is None:
            self.eval_safety = c.planner.safety_filter()
        policy = c.planner.build(policy, seed=_EVAL_SEED, safety_filter=self.eval_safety)
        result = run_episodes(policy, self.eval_tasks, config=c.eval_config, num_envs=min(32, c.eval_tasks),
                              threads=c.env_threads)
        out = {"eval_success": float(result["success"].mean()), "eval_collision": float(result["collided"].mean())}
        for n, rate in result["success_by_arms"].items():
            if 1 <= n <= 4:  # by team size, for runs on a mix (columns eval_success_N)
                out[f"eval_success_{n}"] = rate
        return out

    def _rates(self) -> tuple:
        """Success and collision rates over the last 100 training episodes ("" before any)."""
        if not self.outcomes:
            return "", ""
        outcomes = np.array(self.outcomes)
        return float((outcomes == 1).mean()), float((outcomes == -1).mean())

    def _row(self, phase: str, stats: dict, t0: float) -> dict:
        s = self.state
        success, collision = self._rates()
        return {"phase": phase, "updates": s["updates"], "env_steps": s["env_steps"], "transitions": s["transitions"],
                "episodes": s["episodes"], "wall_time": round(s["wall_time"] + time.perf_counter() - t0, 2),
                "train_success": success, "train_collision": collision,
                "curriculum_level": self.env.curriculum_level if self.env.curriculum_level is not None else "",
                "position_tolerance": float(self.env.core.position_tolerance), "replay": len(self.replay),
                "demonstrations": len(self.demos) if self.demos is not None else 0,
                "expert_planned": s["expert_planned"], "expert_stored": s["expert_stored"], **stats}

    def _sync_policy(self) -> None:
        with self._timed("sync"):
            self._arrays = self.sac.actor_arrays()
            self.policy = _core.Policy.from_arrays(self._arrays)

    def _out_of_time(self, t0: float) -> bool:
        """True past time_limit, or once a stop was asked for (SIGINT / SIGTERM, see run)."""
        if self._stop.requested:
            return True
        limit = self.config.time_limit
        return bool(limit) and self.state["wall_time"] + time.perf_counter() - t0 >= limit

    def _stopped_summary(self, t0: float) -> dict:
        """Checkpoints a run stopped on a signal and returns its state, ``stopped`` set."""
        self._checkpoint(t0)
        self.log.close()
        return {**self._counters(), "stopped": True, "profile": self.profile(), "worker_nodes": []}

    def _checkpoint(self, t0: float) -> float:
        """Checkpoints with the wall time up to now; returns the new interval start."""
        now = time.perf_counter()
        self.state["wall_time"] += now - t0
        with self._timed("checkpoint"):
            self.save_checkpoint()
        return now

    def run(self) -> dict:
        """Trains until total_updates (or time_limit) and returns the final state with the last
        evaluation; writes policy.armadapl (and best.armadapl).

        A SIGINT or SIGTERM (in the main thread) asks the run to stop: it finishes the call in
        progress (an update, a round of rollouts, an evaluation), writes policy.armadapl and a
        checkpoint, and returns with ``stopped`` True, so that ``resume`` continues where it
        stopped with nothing lost. A second SIGINT interrupts at once (KeyboardInterrupt), back
        to the last checkpoint."""
        with _StopOnSignal() as stop:
            self._stop = stop
            return self._run()

    def _run(self) -> dict:
        c, s = self.config, self.state
        t0 = time.perf_counter()
        if self.demos is not None and c.prefill_demonstrations and not s["prefilled"]:
            with self._timed("expert"):
                self._prefill()
            t0 = self._checkpoint(t0)
        # Behaviour-cloning warm start, with DAgger rounds.
        warm = c.bc_updates + c.bc_dagger_rounds * c.bc_dagger_updates
        if s["bc_steps"] < warm:
            self.sac.set_actor_learning_rate(c.bc_lr or c.actor_lr)
            bar = self._bar(warm, "bc warm start", "step")
            if bar is not None:
                bar.update(s["bc_steps"])
            loss = float("nan")
            while s["bc_steps"] < warm and not self._out_of_time(t0):
                if s["dagger_rounds"] < c.bc_dagger_rounds and \
                        s["bc_steps"] >= c.bc_updates + s["dagger_rounds"] * c.bc_dagger_updates:
                    with self._timed("dagger"):
                        info = self._dagger_round()
                    if bar is not None:
                        bar.write(f"dagger round {s['dagger_rounds']}: rollout success {info['success']:.3f}, "
                                  f"{info['stored']} of {info['states']} visited states labelled")
                    self.log.write(self._row("dagger", {"bc_loss": loss, "train_success": info["success"]}, t0))
                    t0 = self._checkpoint(t0)
                    continue
                with self._timed("sampling"):
                    batch = self.demos.sample(c.batch)
                with self._timed("updates"):
                    loss = self.sac.bc_update(batch)
                s["bc_steps"] += 1
                if bar is not None:
                    bar.update(1)
                if s["bc_steps"] % c.log_every == 0:
                    self.log.write(self._row("bc", {"bc_loss": loss}, t0))
                if s["bc_steps"] % c.checkpoint_every == 0 and s["bc_steps"] < warm:
                    t0 = self._checkpoint(t0)
            if bar is not None:
                bar.close()
            self._sync_policy()
            if self._stop.requested and s["bc_steps"] < warm:
                return self._stopped_summary(t0)
            if s["bc_steps"] == warm:
                self.policy.save(str(self.run_dir / "bc.armadapl"))  # the "No RL (BC)" policy of this run
                if c.eval_tasks:  # the warm start's own result: where the SAC curve starts from
                    self.log.write(self._row("bc", {"bc_loss": loss, **self.evaluate()}, t0))
                t0 = self._checkpoint(t0)
        # SAC.
        self.sac.set_actor_learning_rate(c.actor_lr)
        env_seed = (c.seed * 1_000_003 + s["resumes"]) % (2**63)
        self._sync_policy()
        self.rollouts = self._rollouts(env_seed)
        try:
            return self._sac(t0)
        finally:
            self.rollouts.close()

    def _sac(self, t0: float) -> dict:
        c, s = self.config, self.state
        bar = self._bar(c.total_updates, "sac", "update")
        if bar is not None:
            bar.update(s["updates"])
        last_eval = None
        stats = s.get("last", {})
        while s["updates"] < c.total_updates and not self._out_of_time(t0):
            self._collect()
            s["rounds"] += 1
            if len(self.replay) < c.warmup:
                continue
            for _ in range(c.updates_per_round):
                critic_only = s["critic_warmup_done"] < c.critic_warmup_updates
                with self._timed("sampling"):
                    batch = self._batch()
                with self._timed("updates"):
                    stats = self.sac.update(batch, update_actor=not critic_only)
                if critic_only:
                    s["critic_warmup_done"] += 1
                    if s["critic_warmup_done"] % c.checkpoint_every == 0:
                        t0 = self._checkpoint(t0)
                    continue
                s["updates"] += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(success=self._rates()[0], level=self.env.curriculum_level)
                row = None
                if c.eval_every and s["updates"] % c.eval_every == 0:
                    self._sync_policy()
                    last_eval = self.evaluate()
                    row = self._row("sac", {**stats, **last_eval}, t0)
                    if last_eval["eval_success"] > s["best_eval"]:
                        s["best_eval"] = last_eval["eval_success"]
                        self.policy.save(str(self.run_dir / "best.armadapl"))
                elif s["updates"] % c.log_every == 0:
                    row = self._row("sac", stats, t0)
                if row is not None:
                    self.log.write(row)
                if s["updates"] % c.checkpoint_every == 0:
                    s["last"] = {k: float(v) for k, v in stats.items()}
                    self.policy.save(str(self.run_dir / "policy.armadapl"))
                    t0 = self._checkpoint(t0)
                if s["updates"] >= c.total_updates or self._stop.requested:
                    break
            self._sync_policy()
        if bar is not None:
            bar.close()
        self._sync_policy()
        if self._stop.requested and s["updates"] < c.total_updates:
            self.policy.save(str(self.run_dir / "policy.armadapl"))
            return self._stopped_summary(t0)
        final_eval = self.evaluate() if c.eval_tasks else {}
        self.log.write(self._row("final", {**{k: float(v) for k, v in stats.items()}, **final_eval}, t0))
        if final_eval and final_eval["eval_success"] > s["best_eval"]:
            s["best_eval"] = final_eval["eval_success"]
            self.policy.save(str(self.run_dir / "best.armadapl"))
        self.policy.save(str(self.run_dir / "policy.armadapl"))
        self._checkpoint(t0)
        self.log.close()
        profile = self.profile()
        (self.run_dir / "profile.json").write_text(json.dumps(profile, indent=1))
        return {**self._counters(), **final_eval, "profile": profile, "worker_nodes": list(self.rollouts.nodes)}

    def _counters(self) -> dict:
        """The loop state a run returns: its counters, without the streams, queues and outcomes."""
        return {k: v for k, v in self.state.items() if k not in ("outcomes", "rng", "replay_rng", "demo_rng",
                                                                 "pending_failures", "pending_visited", "last",
                                                                 "workers")}


class _StopOnSignal:
    """While a run trains in the main thread, its first SIGINT or SIGTERM sets ``requested`` (the
    loop then stops at the next update, checkpointed); a second SIGINT raises KeyboardInterrupt.
    The previous handlers come back on exit. Elsewhere (a thread) nothing is installed."""

    def __init__(self):
        self.requested = False
        self._previous = {}

    def __enter__(self) -> "_StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        print(f"\narmada train: {signal.Signals(signum).name}: stopping after the current step, with a checkpoint "
              "(--resume continues; a second Ctrl-C stops at once, back to the last checkpoint)", file=sys.stderr,
              flush=True)

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


#: Where a run's wall time goes (state["profile"], seconds summed over resumes): gradient updates,
#: batch sampling, the policy's exploratory actions, the planner's homing and safety filter (config planner), env steps,
#: replay insertion, expert planning and execution (on failure and the prefill), DAgger rounds,
#: held-out evaluations, checkpoints and policy synchronisation; the rest of the wall time is the
#: Python loop itself.
PROFILE_PARTS = ("updates", "sampling", "act", "safety", "env", "buffer", "expert", "dagger", "eval", "checkpoint",
                 "sync", "rollouts")

#: The files of a run that a fresh machine needs to continue it (the rest is rebuilt): paths
#: relative to the run directory, the latest checkpoint's name standing for <latest>.
SMALL_STATE = ("config.yaml", "log.csv", "checkpoints/latest", "checkpoints/<latest>/sac.pt",
               "checkpoints/<latest>/state.json")


def export_state(run, dest) -> list:
    """Copies the small state of the run in ``run`` (networks, optimisers, targets, counters,
    curriculum level, random streams, the log: :data:`SMALL_STATE`, a few MB) to ``dest``, to
    commit at the end of a working step. ``train(None, out=dest, resume=True)`` continues it on
    any machine: the buffers are rebuilt (warm-start demonstrations replanned, the replay buffer
    refilled by new rollouts). Returns the files written."""
    run, dest = Path(run), Path(dest)
    latest = run / "checkpoints" / "latest"
    if not latest.exists():
        raise FileNotFoundError(f"{run} holds no checkpoint to export")
    name = latest.read_text().strip()
    written = []
    for rel in SMALL_STATE:
        rel = rel.replace("<latest>", name)
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        shutil.copyfile(run / rel, tmp)
        os.replace(tmp, target)
        written.append(target)
    return written


def train(config="fast", out="runs/default", resume: bool = False, progress: bool = True,
          ray_address: str | None = None, workers: int = 1, **overrides) -> dict:
    """Trains a policy (see the module docstring). ``config`` is a preset name ("paper", "fast"),
    a YAML path or a :class:`TrainConfig`; keyword overrides change single options. With
    ``resume`` the run in ``out`` continues from its latest checkpoint with its saved config
    (``config`` may then be None); overrides, or a config that differs from the saved one, may
    change only :data:`RESUMABLE_CHANGES` (budget and threads).
    With ``ray_address`` (None: no Ray; "" for Ray's default cluster, or an address) the rollouts
    run on ``workers`` Ray actors (:mod:`armada.rollouts`); the learner, its buffers, logs and
    checkpoints stay in this process, and a run may resume with another worker count or without
    Ray. Returns the summary; the policy is ``out/policy.armadapl``."""
    cfg = None
    if config is not None:
        cfg = config if isinstance(config, TrainConfig) else TrainConfig.from_yaml(config)
        if overrides:
            cfg = cfg.replace(**overrides)
    elif overrides:
        if not resume:
            raise ValueError("overrides need a config to change")
        cfg = TrainConfig.from_yaml(Path(out) / "config.yaml").replace(**overrides)
    return Trainer(cfg, out, resume=resume, progress=progress, ray_address=ray_address, workers=workers).run()


def load_log(run) -> dict:
    """A run's log.csv as numpy arrays by column (empty cells are NaN; "phase" stays strings)."""
    with open(Path(run) / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    out = {}
    for k in _LOG_FIELDS:
        if k == "phase":
            out[k] = np.array([r[k] for r in rows])
        else:
            out[k] = np.array([float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows])
    return out


def plot_learning_curves(runs: dict, path=None, per_size: bool | None = None):
    """Success against env steps and against wall time for runs {label: run directory}: the
    training success (at the curriculum's tolerance, last 100 episodes) and the held-out success
    at 2 cm / 0.1 rad (from the end of the warm start, marked by a dotted line, on), and with
    ``per_size`` (default: for a single run) for a run on a team-size mix, the held-out success of
    each team size (dashed). Returns the matplotlib figure (saved to ``path`` when given)."""
    if per_size is None:
        per_size = len(runs) == 1
    import matplotlib
    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, run in runs.items():
        log = load_log(run)
        sac = ~np.isin(log["phase"], ("bc", "dagger"))
        ev = ~np.isnan(log["eval_success"])  # the warm start's evaluation (a "bc" row) included
        for ax, x in zip(axes, ("env_steps", "wall_time")):
            xs = log[x] if x == "env_steps" else log[x] / 3600.0
            line, = ax.plot(xs[sac], log["train_success"][sac], alpha=0.5, label=f"{label}: training (curriculum)")
            ax.plot(xs[ev], log["eval_success"][ev], "o-", color=line.get_color(), label=f"{label}: held-out 2 cm")
            sizes = [n for n in range(1, 5) if per_size and np.isfinite(log[f"eval_success_{n}"][ev]).any()]
            for k, n in enumerate(sizes if len(sizes) > 1 else []):
                # One run: a colour per team size; several: the run's colour, a marker per size.
                color = plt.cm.viridis(k / max(1, len(sizes) - 1) * 0.85) if len(runs) == 1 else line.get_color()
                ax.plot(xs[ev], log[f"eval_success_{n}"][ev], ls="--", marker="vs^D"[(n - 1) % 4], ms=3, lw=0.8,
                        color=color, label=f"{label}: held-out, {n} arm{'s' if n > 1 else ''}")
            if (~sac).any():  # where the warm start (demonstrations, cloning) ended
                ax.axvline(xs[~sac][-1], color=line.get_color(), ls=":", lw=1)
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("wall time (h)")
    for ax in axes:
        ax.set_xlim(left=0)
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
