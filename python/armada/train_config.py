"""The options of a training run (:class:`TrainConfig`): YAML presets in configs/train/, read
and validated here; :func:`armada.train.train` runs them."""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

from .envs import config_dir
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


def _env_with(config, changes: dict):
    """The env config ``config`` (a preset name or YAML path) with the fields of ``changes`` set:
    ValueError naming a field it does not have or a value it refuses."""
    from .envs import load_env_config
    if not changes:
        return load_env_config(config)
    import yaml
    from ._core import EnvConfig
    base = yaml.safe_load(load_env_config(config).to_yaml()) or {}
    fields = set(base) - {"curriculum"}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ValueError(f"env_set: unknown env config fields {unknown}; expected some of {sorted(fields)}")
    try:
        return EnvConfig.from_yaml_string(yaml.safe_dump({**base, **changes}))
    except ValueError as e:
        raise ValueError(f"env_set: {e}") from None


def _with_base(data: dict, path: Path, seen: list) -> dict:
    """A preset's options on top of those of the preset its ``base`` key names (a preset name in
    configs/train/ or a path relative to the file; bases may have bases). ValueError for a cycle."""
    import yaml
    if "base" not in data:
        return data
    data = dict(data)
    name = str(data.pop("base"))
    base = Path(name) if Path(name).suffix else config_dir() / "train" / f"{name}.yaml"
    if base.suffix and not base.is_absolute() and not base.exists():
        base = path.parent / base
    if not base.exists():
        raise FileNotFoundError(f"{path}: expected base to name a training preset or file, got {name!r}")
    if base.resolve() in seen:
        raise ValueError(f"{path}: the bases form a cycle through {base}")
    parent = yaml.safe_load(base.read_text()) or {}
    if not isinstance(parent, dict):
        raise ValueError(f"{base}: expected a mapping of options")
    return {**_with_base(parent, base, [*seen, base.resolve()]), **data}


@dataclass
class TrainConfig:
    """Options of :func:`train` (the defaults are the ``paper`` preset, configs/train/paper.yaml)."""

    # -- env ---------------------------------------------------------------------------------
    env: str = "curriculum"
    """Env config: a preset name in configs/env/ or a YAML path (the curriculum preset tightens the
    tolerances as the policy succeeds)."""
    env_set: dict = field(default_factory=dict)
    """EnvConfig fields set on top of both ``env`` and ``eval_config`` (names and values as in an
    env YAML, e.g. ``{team_reward: 0.0}``): the ablations' rewards and observation
    (``paper-selfish``, ``paper-individualistic``). Empty: the presets as they are."""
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
    escape, safety filter; in YAML a mapping of its ``to_dict``). Its homing, escape and filter are
    part of the env: the rollouts' actions pass through them before the env steps and the replay buffer keeps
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
    total_env_steps: int = 0
    """Env steps of SAC's rollouts after which the run ends, like total_updates (0: no limit):
    with time_limit, the same budget for runs that differ in cost per update (Table 2's rows)."""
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
        return cls.from_dict(_with_base(data, p, [p.resolve()]))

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
                     "eval_tasks", "total_env_steps"):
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
        if not isinstance(self.env_set, dict):
            raise ValueError(f"expected env_set to be a mapping of env config fields, got {self.env_set!r}")
        if self.env_set:
            self.env_config()  # unknown fields and values out of range raise here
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

    def env_config(self):
        """The training env's config: ``env`` with ``env_set`` on top (an armada.EnvConfig)."""
        return _env_with(self.env, self.env_set)

    def eval_env_config(self):
        """The evaluations' env config: ``eval_config`` with ``env_set`` on top."""
        return _env_with(self.eval_config, self.env_set)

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
