"""A decentralized safety filter for any planner's actions (C++: planning/safety_filter.hpp).

Each arm, from its own observation alone, scales its action by the first of a few factors whose
commanded configuration (its joints plus the scaled action) keeps ``clearance`` metres from its
neighbours at their current joints and is free of self and ground contact; where no factor keeps
the clearance (the arm is already that close) the first one free of contact is taken, and where
none is, the arm holds still. It needs no communication: an arm's sequence already holds its
neighbours' joints and base poses.

    shielded = armada.Shielded(armada.pretrained_policy(), 0.01)   # any object with act(obs)
    armada.evaluate(shielded, tasks)            # or armada evaluate --spec none --safety-clearance 0.01

A planner's filter is one part of its spec (:class:`armada.PlannerSpec`).
"""

from __future__ import annotations

import numpy as np

from . import _core


class SafetyFilter:
    """Scales each arm's action down where it would bring the arm within ``clearance`` (m) of a
    neighbour, or into contact with itself, a neighbour or the ground; with its team options it
    also yields to stuck neighbours and slides round obstacles.

    Its options are :class:`armada._core.SafetyFilterOptions`; their names and meanings are listed
    once, in C++ (``SafetyFilterOptions.fields()``, ``help(armada._core.SafetyFilterOptions)``).

    Args:
        options: a ``SafetyFilterOptions``, a dict of some of its options, or a clearance (m);
            None: the defaults.
        **changes: options by name, over ``options`` (``SafetyFilter(0.01, lead=2.0)``).

    ValueError names an unknown option or the first out of range.
    """

    def __init__(self, options=None, **changes):
        if isinstance(options, _core.SafetyFilterOptions):
            data = options.to_dict()
        elif isinstance(options, dict):
            data = dict(options)
        elif options is None:
            data = {}
        else:
            data = {"clearance": float(options)}
        self.options = _core.SafetyFilterOptions.from_dict({**data, **changes})
        self.core = _core.SafetyFilter(self.options)  # ValueError for an unknown backend

    @staticmethod
    def describe(options) -> str:
        """" + safety filter (1 cm, lead 2, ...)": the clearance, and the options off their
        defaults named as their fields (the one label rule of every planner)."""
        data = options.to_dict()
        defaults = _core.SafetyFilterOptions.defaults()
        extra = "".join(f", {k} {_shown(v)}" for k, v in data.items() if k != "clearance" and v != defaults[k])
        return f" + safety filter ({data['clearance'] * 100:g} cm{extra})"

    def filter(self, observation: dict, actions) -> tuple[np.ndarray, np.ndarray]:
        """(filtered actions (..., 6), applied factors (...)) for observations {"sequence": (..., S,
        107), "length": (...)} and actions (..., 6), shaped as :class:`armada.VecEnv` (E, A, ...),
        :class:`armada.MultiArmEnv` (A, ...) or one PettingZoo agent ((S, 107), length (1,),
        action (6,)) give them."""
        seq = np.asarray(observation["sequence"])
        length = np.asarray(observation["length"])
        if seq.ndim == 2:  # one PettingZoo agent
            out, applied = self.core.filter(seq[None], length.reshape(1), np.asarray(actions)[None])
            return out[0], applied[0]
        return self.core.filter(seq, length, actions)


def _shown(value) -> str:
    if isinstance(value, list):
        return "/".join(f"{x:g}" for x in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


class Shielded:
    """A planner whose actions pass through a :class:`SafetyFilter`: ``act(obs)`` as the planner's,
    so it runs wherever that does (:func:`armada.evaluate`, :func:`armada.run_episodes`, envs).

    Args:
        planner: an object with ``act(observation) -> actions`` (an :class:`armada.Policy`, the
            shipped policies, :class:`armada.JacobianBaseline`).
        safety: a :class:`SafetyFilter`, or what makes one (its options, a dict of them, a clearance in m).

    ``arm_steps``, ``scaled`` and ``changed`` count the arm actions filtered, those scaled down
    (factor < 1), and those the filter changed in any way (scaled, yielding or sliding);
    ``last_changed`` flags the arms whose action the last ``act`` changed (shaped as the
    observation's ``length``).
    """

    uses_env = False

    def __init__(self, planner, safety: SafetyFilter | float = 0.01):
        if not hasattr(planner, "act"):
            raise TypeError(f"expected a planner with act(observation), got {type(planner).__name__}")
        self.planner = planner
        self.safety = safety if isinstance(safety, SafetyFilter) else SafetyFilter(safety)
        self.label = getattr(planner, "label", type(planner).__name__) + SafetyFilter.describe(self.safety.options)
        self.arm_steps = 0
        self.scaled = 0
        self.changed = 0
        self.last_changed = np.zeros(0, bool)

    def act(self, observation: dict) -> np.ndarray:
        """The planner's actions for ``observation``, filtered."""
        proposed = np.asarray(self.planner.act(observation))
        out, applied = self.safety.filter(observation, proposed)
        active = np.asarray(observation["length"]).reshape(applied.shape) > 0
        self.arm_steps += int(active.sum())
        self.scaled += int((active & (applied < 1)).sum())
        moved = np.abs(np.asarray(out) - proposed.reshape(np.shape(out))).max(axis=-1) > 1e-9
        self.last_changed = active & moved.reshape(active.shape)
        self.changed += int(self.last_changed.sum())
        return out
