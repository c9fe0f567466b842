"""A decentralized safety filter for any planner's actions (C++: planning/safety_filter.hpp).

Each arm, from its own observation alone, scales its action by the first of a few factors whose
commanded configuration (its joints plus the scaled action) keeps ``clearance`` metres from its
neighbours at their current joints and is free of self and ground contact; where no factor keeps
the clearance (the arm is already that close) the first one free of contact is taken, and where
none is, the arm holds still. It needs no communication: an arm's sequence already holds its
neighbours' joints and base poses.

    shielded = armada.Shielded(armada.pretrained_policy())     # any object with act(obs)
    armada.evaluate(shielded, tasks)                          # or armada evaluate --safety 0.01
"""

from __future__ import annotations

import numpy as np

from . import _core


class SafetyFilter:
    """Scales each arm's action down where it would bring the arm within ``clearance`` (m) of a
    neighbour, or into contact with itself, a neighbour or the ground.

    Args:
        clearance: separation (m) kept from neighbours at their current joints; 0 checks contact only.
        scales: factors tried in order, each in (0, 1], decreasing; an arm whose every factor fails holds still.
        backend: collision backend of the checks ("native": the exact geometry).
        reach: fraction of the scaled action whose configuration is checked, in (0, 1]: 1 (the
            default) checks the commanded joint target, about 0.215 where the env's step takes the arm.
        lead: steps of each neighbour's latest motion to extrapolate, >= 0: with ``lead`` L > 0 the
            action must also keep clear of the neighbours at q(t) + L (q(t) - q(t-1)), where they are
            headed (falling back to their current joints alone where no factor passes both); 0 (the
            default): their current joints only.
        resolution: spacing (rad) of the checks along the way, >= 0: with r > 0 the configurations
            between the arm's joints and the checked one are checked too, at most r apart in every
            joint (the env's step moves the arm along that segment); 0 (the default): the end only.
        yield_step: yielding (rad, >= 0; 0, the default: off): an arm within ``yield_distance`` (m)
            of a stuck neighbour (its joints stopped since t-1, its end effector ``yield_tolerance``
            (m) or more from its target and farther from it than the arm's own) replaces its action
            by a step this large (in its largest joint) up the gradient of their separation, then
            filters that step. Of two arms only the one nearer its target yields, from its own
            observation alone, so deadlocks where each arm waits on another can clear. A neighbour
            counts as stopped when none of its joints moved more than ``yield_stopped`` (rad) since
            t-1 (``float("inf")``: every neighbour short of its target, moving or not).
        slide: sliding (>= 0; 0, the default: off): an arm whose own action every factor stops
            tries once more with the action's part toward the obstacle removed and a push away of
            ``slide`` times its largest joint step, both along the gradient of the separation from
            it. The obstacle is the arm itself and the ground where the action's way meets them,
            else its nearest neighbour within ``yield_distance``. That action is filtered like any,
            so that the arm goes round the obstacle instead of holding still. ``core.slides``
            counts them.
        yield_progress: with yielding, a moving neighbour that came less than this (m) nearer its
            target since t-1 counts as stuck too (>= 0; 0, the default: stopped neighbours only),
            so that an arm that slides or wanders round a blocked spot without arriving is made
            way for.
    """

    def __init__(self, clearance: float = 0.01, scales=(1.0, 0.5, 0.25), backend: str = "native",
                 reach: float = 1.0, lead: float = 0.0,
                 resolution: float = 0.0, yield_step: float = 0.0, yield_distance: float = 0.05,
                 yield_tolerance: float = 0.02, yield_stopped: float = 1e-3, slide: float = 0.0,
                 yield_progress: float = 0.0):
        self.options = _core.SafetyFilterOptions()
        self.options.clearance = float(clearance)
        self.options.scales = [float(s) for s in scales]
        self.options.reach = float(reach)
        self.options.lead = float(lead)
        self.options.resolution = float(resolution)
        self.options.yield_step = float(yield_step)
        self.options.yield_distance = float(yield_distance)
        self.options.yield_tolerance = float(yield_tolerance)
        self.options.yield_stopped = float(yield_stopped)
        self.options.yield_progress = float(yield_progress)
        self.options.slide = float(slide)
        self.options.backend = str(backend)
        self.core = _core.SafetyFilter(self.options)  # ValueError for bad options or an unknown backend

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


class Shielded:
    """A planner whose actions pass through a :class:`SafetyFilter`: ``act(obs)`` as the planner's,
    so it runs wherever that does (:func:`armada.evaluate`, :func:`armada.run_episodes`, envs).

    Args:
        planner: an object with ``act(observation) -> actions`` (an :class:`armada.Policy`, the
            shipped policies, :class:`armada.JacobianBaseline`).
        safety: a :class:`SafetyFilter`, or a clearance (m) for one with the default factors.

    ``arm_steps`` and ``scaled`` count the arm actions filtered and those scaled down (factor < 1).
    """

    uses_env = False

    def __init__(self, planner, safety: SafetyFilter | float = 0.01):
        if not hasattr(planner, "act"):
            raise TypeError(f"expected a planner with act(observation), got {type(planner).__name__}")
        self.planner = planner
        self.safety = safety if isinstance(safety, SafetyFilter) else SafetyFilter(clearance=float(safety))
        self.label = f"{getattr(planner, 'label', type(planner).__name__)} + safety filter " \
                     f"({self.safety.options.clearance * 100:g} cm)"
        self.arm_steps = 0
        self.scaled = 0

    def act(self, observation: dict) -> np.ndarray:
        """The planner's actions for ``observation``, filtered."""
        out, applied = self.safety.filter(observation, self.planner.act(observation))
        active = np.asarray(observation["length"]).reshape(applied.shape) > 0
        self.arm_steps += int(active.sum())
        self.scaled += int((active & (applied < 1)).sum())
        return out
