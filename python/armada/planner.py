"""The planner spec: how a network (or any planner acting on observations) is run as a planner.

A :class:`PlannerSpec` holds the settings that turn the shared network into the planner that
``evaluate`` and ``demo`` run, and nothing else:

- ``temperature``: each arm draws its mixture component at this temperature
  (:meth:`armada.Policy.set_sampling`; 0: the likeliest component, deterministic);
- ``homing``: an arm whose end effector is nearer its target than this takes the Jacobian
  baseline's damped least-squares step instead (:class:`armada.Homing`; 0: never);
- ``escape``, ``escape_progress``, ``escape_steps``, ``escape_step``: an arm that has not come
  ``escape_progress`` (m) nearer its target in ``escape`` steps takes the Jacobian baseline's
  step (at most ``escape_step`` rad per joint) for the next ``escape_steps``
  (:class:`armada.Escape`; ``escape`` 0: never); with ``escape_retreat`` > 0 an escaping arm that
  is held (and not within 5 cm of its target) steps toward home instead, at most that many rad per joint;
- ``safety``: the team safety filter's options (:class:`armada._core.SafetyFilterOptions`, whose
  fields and their meanings are listed once, in C++: ``SafetyFilterOptions.fields()``), or None
  for no filter (:class:`armada.SafetyFilter`, :class:`armada.Shielded`).

Every part is decentralized: each arm decides from its own observation. One spec is stored in
a shipped policy's record (:func:`armada.pretrained.pretrained_spec`) and is what
:func:`armada.evaluate` (``spec=``), training (``TrainConfig.planner``), Ray workers, the CLI
(flags generated from the fields: :meth:`PlannerSpec.add_arguments`) and the scripts take::

    spec = armada.PlannerSpec(temperature=2.0, homing=0.05, safety={"clearance": 0.01, "lead": 2.0})
    planner = spec.build(armada.Policy.load("policy.armadapl"))      # Shielded(Escape(Homing(policy)))
    armada.evaluate(planner, tasks)           # or armada.evaluate("policy", tasks, policy=path, spec=spec)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from . import _core
from .baselines import Homing
from .escape import Escape
from .safety import SafetyFilter, Shielded

SafetyFilterOptions = _core.SafetyFilterOptions


def _nonnegative(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"expected the planner's {name} to be a number, got {value!r}") from None
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"expected the planner's {name} >= 0, got {value!r}")
    return x


@dataclass
class PlannerSpec:
    """How a policy runs as a planner: sampling temperature, homing radius and safety filter.

    ``safety`` may be given as a dict of filter options (the others keep their defaults,
    ``SafetyFilterOptions.defaults()``); it is kept as a :class:`armada._core.SafetyFilterOptions`.
    Construction validates every setting (ValueError naming the first bad one).
    """

    temperature: float = field(default=0.0, metadata={
        "help": "each arm draws its mixture component at this temperature (Policy.set_sampling); "
                "0: the likeliest component, deterministic"})
    homing: float = field(default=0.0, metadata={
        "help": "an arm whose end effector is less than this (m) from its target takes the Jacobian "
                "baseline's damped least-squares step instead (armada.Homing); 0: never"})
    escape: float = field(default=0.0, metadata={
        "help": "an arm that has not come escape_progress nearer its target in this many steps takes the Jacobian "
                "baseline's step for the next escape_steps (armada.Escape); 0: never"})
    escape_progress: float = field(default=0.02, metadata={
        "help": "progress (m) an arm must make toward its target within the escape window"})
    escape_steps: float = field(default=25.0, metadata={
        "help": "steps of the Jacobian baseline's step once an arm has stalled"})
    escape_step: float = field(default=1.0, metadata={
        "help": "largest joint step (rad) of the escape's action"})
    escape_retreat: float = field(default=0.0, metadata={
        "help": "an escaping arm whose last action was held steps toward home, at most this many rad per joint "
                "(armada.Escape); 0: never"})
    safety: SafetyFilterOptions | None = field(default=None, metadata={
        "help": "the team safety filter's options (armada.SafetyFilter); None: no filter"})

    def __post_init__(self):
        self.temperature = _nonnegative("temperature", self.temperature)
        self.homing = _nonnegative("homing", self.homing)
        self.escape = _whole("escape", self.escape, 0)
        self.escape_steps = _whole("escape_steps", self.escape_steps, 1)
        self.escape_progress = _positive("escape_progress", self.escape_progress, "m")
        self.escape_step = _positive("escape_step", self.escape_step, "rad")
        self.escape_retreat = _nonnegative("escape_retreat", self.escape_retreat)
        if isinstance(self.safety, dict):
            self.safety = SafetyFilterOptions.from_dict(self.safety)
        elif self.safety is not None:
            if not isinstance(self.safety, SafetyFilterOptions):
                raise TypeError(f"expected the planner's safety to be SafetyFilterOptions, a dict of its options or "
                                f"None, got {type(self.safety).__name__}")
            self.safety = SafetyFilterOptions.from_dict(self.safety.to_dict())  # a validated copy

    # -- plain data --------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict | None) -> "PlannerSpec":
        """A spec from plain data (``to_dict``'s, a record's "planner" entry); None: the empty spec
        (the network alone, deterministic). Unknown keys raise ValueError naming them."""
        if data is None:
            return cls()
        if isinstance(data, PlannerSpec):
            return cls.from_dict(data.to_dict())
        if not isinstance(data, dict):
            raise ValueError(f"expected a planner spec as a mapping, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown planner settings {unknown}; expected some of {names}")
        return cls(**data)

    def to_dict(self) -> dict:
        """The spec as plain data (JSON / YAML): every setting, the filter's every option."""
        return {"temperature": self.temperature, "homing": self.homing, "escape": self.escape,
                "escape_progress": self.escape_progress, "escape_steps": self.escape_steps,
                "escape_step": self.escape_step, "escape_retreat": self.escape_retreat,
                "safety": None if self.safety is None else self.safety.to_dict()}

    @classmethod
    def load(cls, path) -> "PlannerSpec":
        """A spec from a JSON or YAML file holding :meth:`to_dict`'s mapping (or a record whose
        "planner" entry holds it)."""
        import yaml
        text = Path(path).read_text()
        data = json.loads(text) if str(path).endswith(".json") else yaml.safe_load(text)
        if isinstance(data, dict) and "planner" in data and "temperature" not in data:
            data = data["planner"]
        return cls.from_dict(data)

    def replace(self, **changes) -> "PlannerSpec":
        """A copy with some settings changed: ``temperature``, ``homing``, the ``escape`` settings,
        ``safety`` (options, a
        dict of them, or None: no filter), and ``safety_NAME`` for one filter option (a spec
        without a filter gets one, the other options at their defaults). ValueError for an
        unknown name."""
        data = self.to_dict()
        for key, value in changes.items():
            if key in _SCALARS:
                data[key] = value
            elif key == "safety":
                data["safety"] = value.to_dict() if isinstance(value, SafetyFilterOptions) else value
            elif key.startswith("safety_") and key[7:] in SafetyFilterOptions.defaults():
                data["safety"] = {**(data["safety"] or {}), key[7:]: value}
            else:
                raise ValueError(f"unknown planner setting {key!r}; expected {', '.join(_SCALARS)}, safety or "
                                 f"safety_NAME for NAME in {list(SafetyFilterOptions.defaults())}")
        return PlannerSpec.from_dict(data)

    # -- the planner -------------------------------------------------------------------------------
    def safety_filter(self) -> SafetyFilter | None:
        """A :class:`armada.SafetyFilter` of the spec's options (None without one)."""
        return None if self.safety is None else SafetyFilter(self.safety)

    def build(self, planner, seed: int = 0, safety_filter: SafetyFilter | None = None):
        """``planner`` run as the spec says: an :class:`armada.Policy` set to sample at
        ``temperature`` from ``seed`` (its sampling is set in place; a mixture head at 0 becomes
        deterministic), wrapped by :class:`armada.Homing` (``homing`` > 0) and behind
        :class:`armada.Shielded` (``safety``). ``safety_filter`` may pass a filter of the same
        options to reuse, with the checkers it has built. The result acts as the planner does
        (``act(observation)``); :func:`armada.pretrained.innermost` finds the planner inside.
        ValueError for a temperature > 0 on a planner that does not sample (not a mixture head)."""
        if not hasattr(planner, "act"):
            raise TypeError(f"expected a planner with act(observation), got {type(planner).__name__}")
        mixture = isinstance(planner, _core.Policy) and planner.components > 1
        if self.temperature > 0 and not mixture:
            raise ValueError(f"a planner temperature samples a mixture head's components; "
                             f"{getattr(planner, 'label', type(planner).__name__)} has none")
        if mixture:
            planner.set_sampling(self.temperature, int(seed))
        if self.homing > 0:
            planner = Homing(planner, self.homing)
        if self.escape > 0:
            planner = Escape(planner, self.escape, self.escape_progress, self.escape_steps, self.escape_step,
                             retreat=self.escape_retreat)
        if self.safety is not None:
            if safety_filter is None:
                safety_filter = SafetyFilter(self.safety)
            elif safety_filter.options != self.safety:
                raise ValueError("expected a safety filter of the spec's options to reuse")
            planner = Shielded(planner, safety_filter)
        return planner

    def label(self) -> str:
        """The spec's part of a planner's label, ", sampled at T 2, homing within 5 cm + safety
        filter (1 cm, lead 2, ...)" ("" for the empty spec): the filter's options off their
        defaults, named as their fields."""
        out = f", sampled at T {self.temperature:g}" if self.temperature > 0 else ""
        if self.homing > 0:
            out += Homing.describe(self.homing)
        if self.escape > 0:
            out += Escape.describe(self.escape, self.escape_progress, self.escape_steps, self.escape_step,
                                   self.escape_retreat)
        if self.safety is not None:
            out += SafetyFilter.describe(self.safety)
        return out

    # -- command lines -----------------------------------------------------------------------------
    @staticmethod
    def add_arguments(parser: argparse.ArgumentParser) -> None:
        """Adds the spec's flags to ``parser``, generated from its fields: ``--spec`` (a spec file,
        a shipped policy's name for its recorded spec, or "none": the network alone),
        ``--temperature``, ``--homing``, ``--safety-NAME`` for each filter option
        (``SafetyFilterOptions.fields()``) and ``--no-safety``. Each flag left out keeps the base
        spec's value (:meth:`from_arguments`)."""
        group = parser.add_argument_group("planner spec (armada.PlannerSpec)")
        group.add_argument("--spec", default=None, metavar="FILE|NAME|none",
                           help="the spec to start from: a JSON/YAML file, a shipped policy's name (its recorded "
                                "spec) or 'none' (no sampling, homing or filter); the flags below change it")
        for f in dataclasses.fields(PlannerSpec):
            if f.name in _SCALARS:
                group.add_argument(f"--{f.name.replace('_', '-')}", dest=f.name, type=float, default=None,
                                   help=f.metadata["help"])
        defaults = SafetyFilterOptions.defaults()
        for name, description in SafetyFilterOptions.fields():
            default = defaults[name]
            kind = _list_of_floats if isinstance(default, list) else type(default)
            shown = ",".join(f"{x:g}" for x in default) if isinstance(default, list) else default
            group.add_argument(f"--safety-{name.replace('_', '-')}", dest=f"safety_{name}", type=kind, default=None,
                               help=f"safety filter option {name} (default {shown}): {description}")
        group.add_argument("--no-safety", action="store_true", help="no safety filter")

    @staticmethod
    def from_arguments(args: argparse.Namespace, base: "PlannerSpec | None" = None) -> "PlannerSpec | None":
        """The spec the flags of :meth:`add_arguments` describe: ``--spec`` (else ``base``, else
        the empty spec) with the flags given changed; None where no flag is given at all (the
        planner runs as it is)."""
        spec = None if args.spec is None else _named_spec(args.spec)
        changes = {k: getattr(args, k) for k in _SCALARS if getattr(args, k) is not None}
        changes.update({f"safety_{n}": getattr(args, f"safety_{n}") for n in SafetyFilterOptions.defaults()
                        if getattr(args, f"safety_{n}") is not None})
        if args.no_safety:
            if any(k.startswith("safety_") for k in changes):
                raise ValueError("--no-safety takes no --safety-* option")
            changes["safety"] = None
        if spec is None and not changes:
            return None
        return (spec or base or PlannerSpec()).replace(**changes)


#: The spec's settings other than the filter's options, in field order (every one a number).
_SCALARS = tuple(f.name for f in dataclasses.fields(PlannerSpec) if f.name != "safety")


def _positive(name: str, value, unit: str) -> float:
    """A number > 0 (ValueError naming the setting otherwise)."""
    x = _nonnegative(name, value)
    if x <= 0:
        raise ValueError(f"expected the planner's {name} > 0 {unit}, got {value!r}")
    return x


def _whole(name: str, value, least: int) -> int:
    """A count of steps: a whole number >= least (ValueError naming the setting otherwise)."""
    x = _nonnegative(name, value)
    if x != int(x) or x < least:
        raise ValueError(f"expected the planner's {name} to be a whole number of steps >= {least}, got {value!r}")
    return int(x)


def _list_of_floats(text: str) -> list:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _named_spec(text: str) -> PlannerSpec:
    """--spec's value: "none", a shipped policy's name (the "planner" entry of its record in the
    package's policies/ folder) or a spec file."""
    if text == "none":
        return PlannerSpec()
    record = Path(__file__).resolve().parent / "policies" / f"{text}.json"
    if "/" not in text and record.exists():
        return PlannerSpec.load(record)
    if not Path(text).exists():
        raise FileNotFoundError(f"--spec {text!r} is neither 'none', a shipped policy's name nor a spec file")
    return PlannerSpec.load(text)
