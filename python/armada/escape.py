"""Escaping: an arm that makes no progress toward its target takes the analytic step for a while.

Behind the team safety filter, most of what is left of a large team's failures are time-outs
in which arms keep moving without arriving: the network proposes a way round a neighbour, the
filter scales it down, the arm turns back and tries again (docs/results/deadlocks.md).
:class:`Escape` watches each arm's own distance to its target over its last ``window`` steps; an
arm that did not come ``progress`` nearer in that time (and is not within the env's 2 cm of its
target) takes the Jacobian baseline's damped least-squares step (:class:`armada.JacobianBaseline`,
its joint step at most ``step`` rad) for the next ``steps`` steps, then returns to the planner
and is watched afresh. The straight step leaves the network's detour, and the filter that comes
after keeps it off its neighbours (sliding along them where it blocks). Each arm decides from its
own observations (its own target error at each step): the rule stays decentralized, with a
memory of ``window`` numbers per arm.

With ``retreat`` > 0, an escaping arm whose last action was held (its joints moved less than
1 mrad since t-1, as the observation's previous joints show) and which is not within 5 cm of its
target steps toward its home configuration instead, by at most ``retreat`` rad per joint: where
the filter stops the straight step as it stopped the network's, the arm makes room
(docs/results/deadlocks.md). An arm nearly there keeps its ground: retreating from within 5 cm
cost 6 points at 10 arms.

The memory follows the episodes of each env without being told: an arm whose base pose changes,
or whose target jumps by more than 5 cm between two calls (a new task; a moving target travels
well under 1 cm a step), starts afresh; :meth:`Escape.reset` forgets everything.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .baselines import JacobianBaseline
from .envs import OBSERVATION_LAYOUT, joint_motion, own_elements

_EE, _TARGET, _BASE = (OBSERVATION_LAYOUT[k] for k in ("ee", "target", "base"))
#: A target that moves more than this (m) between two calls belongs to a new task.
NEW_TASK_JUMP = 0.05
#: Within this distance (m) of its target an arm is never escaping (the env's position tolerance).
ARRIVED = 0.02
#: An arm whose joints moved less than this (rad, largest joint) since t-1 is held (retreat).
HELD = 1e-3
#: Within this distance (m) of its target an escaping arm does not retreat (the shipped homing radius).
KEEP = 0.05
_JOINTS = OBSERVATION_LAYOUT["joints"]


class Escape:
    """``planner`` with its stalled arms taking the analytic step (module docstring).

    Args:
        planner: an object with ``act(observation) -> actions``; None for an escape that only
            :meth:`apply` serves.
        window: steps (>= 1) over which an arm must come ``progress`` nearer its target.
        progress: distance (m, > 0) an arm must gain on its target within ``window`` steps.
        steps: steps (>= 1) of the analytic step once an arm has stalled.
        step: the largest joint step (rad, > 0) of the analytic step's action (the
            :class:`armada.JacobianBaseline`'s ``max_step``; its other settings are its defaults).
        baseline: the :class:`armada.JacobianBaseline` whose step is taken, instead of ``step``'s.
        retreat: the largest joint step (rad, >= 0) of a held escaping arm's step toward ``home``
            (arms within ``KEEP`` of their targets excepted); 0: no retreat.
        home: the joint configuration (6 rad) a retreating arm steps toward; None: the UR5's home
            (``ArmModel.ur5().home``).

    ``escapes`` counts the spells started, ``escaped`` the arm actions replaced, ``retreats`` the
    arm actions that stepped toward home.
    """

    def __init__(self, planner, window: int = 50, progress: float = 0.02, steps: int = 25, step: float = 1.0,
                 baseline: JacobianBaseline | None = None, retreat: float = 0.0, home=None):
        if planner is not None and not hasattr(planner, "act"):
            raise TypeError(f"expected a planner with act(observation), got {type(planner).__name__}")
        if int(window) != window or window < 1 or int(steps) != steps or steps < 1:
            raise ValueError(f"expected an escape window and steps >= 1 (whole steps), got {window} and {steps}")
        if not (np.isfinite(progress) and progress > 0):
            raise ValueError(f"expected an escape progress > 0 m, got {progress}")
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"expected an escape step > 0 rad, got {step}")
        if not (np.isfinite(retreat) and retreat >= 0):
            raise ValueError(f"expected an escape retreat >= 0 rad, got {retreat}")
        home = np.asarray(_core.ArmModel.ur5().home if home is None else home, np.float64)
        if home.shape != (6,) or not np.isfinite(home).all():
            raise ValueError(f"expected a home configuration of 6 finite joint angles, got shape {home.shape}")
        self.planner = planner
        self.retreat, self.home = float(retreat), home
        self.window, self.progress, self.steps = int(window), float(progress), int(steps)
        self.baseline = baseline or JacobianBaseline(max_step=step)
        self.step = float(self.baseline.options.max_step)
        self.label = getattr(planner, "label", type(planner).__name__) + Escape.describe(window, progress, steps,
                                                                                         self.step, self.retreat)
        self.escapes = 0
        self.escaped = 0
        self.retreats = 0
        self.reset()

    @staticmethod
    def describe(window: int, progress: float, steps: int, step: float = 1.0, retreat: float = 0.0) -> str:
        """", escaping for 25 steps after 50 without 2 cm of progress" (" at 0.5 rad" for a step
        other than 1 rad, ", held arms retreating 0.5 rad" with a retreat): the label part."""
        at = f" at {step:g} rad" if step != 1.0 else ""
        back = f", held arms retreating {retreat:g} rad" if retreat > 0 else ""
        return (f", escaping for {int(steps)} steps{at} after {int(window)} without {progress * 100:g} cm of "
                f"progress{back}")

    def reset(self) -> None:
        """Forgets every arm's history (a new batch of episodes)."""
        self._errors = None   # (window + 1, E, A): a ring of target errors, the newest at _head; inf: unknown
        self._head = 0
        self._target = None   # (E, A, 7) targets of the previous call
        self._base = None     # (E, A, 7) base poses of the previous call
        self._left = None     # (E, A) steps of the current spell left

    def act(self, observation: dict) -> np.ndarray:
        """The planner's actions for ``observation``, the stalled arms' replaced."""
        if self.planner is None:
            raise TypeError("this Escape wraps no planner: give it the actions (apply)")
        return self.apply(observation, self.planner.act(observation))

    def apply(self, observation: dict, actions) -> np.ndarray:
        """``actions`` (any planner's for ``observation``: (E, A, 6) for a VecEnv, (A, 6) for one
        env) with the stalled arms taking the baseline's step."""
        seq = np.asarray(observation["sequence"], np.float32)
        length = np.asarray(observation["length"])
        out = np.array(actions, np.float64)
        if seq.ndim == 3:  # one env
            return self.apply({"sequence": seq[None], "length": length[None]}, out[None])[0]
        if seq.ndim != 4 or out.shape != length.shape + (6,):
            raise ValueError(f"expected (E, A, S, 107) sequences and (E, A, 6) actions, got {seq.shape} and {out.shape}")
        E, A = length.shape
        own = own_elements(seq, length)
        error = _norm(own[..., _EE:_EE + 3] - own[..., _TARGET:_TARGET + 3]).astype(np.float64)
        target, base = own[..., _TARGET:_TARGET + 7], own[..., _BASE:_BASE + 7]
        if self._errors is None or self._errors.shape[1:] != (E, A):
            self._errors = np.full((self.window + 1, E, A), np.inf)
            self._head = 0
            self._left = np.zeros((E, A), np.int64)
            new = np.ones((E, A), bool)
        else:
            new = (np.abs(base - self._base).max(-1) > 1e-6) | \
                  (_norm(target[..., :3] - self._target[..., :3]) > NEW_TASK_JUMP)
        self._target, self._base = target.copy(), base.copy()
        if new.any():
            self._errors[:, new] = np.inf
            self._left[new] = 0
        # The ring moves on by one: the newest error in the oldest's place.
        rows = self.window + 1
        self._head = (self._head - 1) % rows
        self._errors[self._head] = error
        # Stalled: known for the whole window, and the best of its last `window` errors is not
        # `progress` below the error `window` steps ago.
        at = (self._head + self.window) % rows
        oldest = self._errors[at]
        recent = np.minimum(self._errors[:at].min(0, initial=np.inf), self._errors[at + 1:].min(0, initial=np.inf))
        stalled = np.isfinite(oldest) & (oldest - recent < self.progress)
        start = stalled & (self._left == 0) & (error > ARRIVED) & (length > 0)
        self.escapes += int(start.sum())
        self._left[start] = self.steps
        if start.any():
            self._errors[:, start] = np.inf  # watched afresh once the spell ends
        on = (self._left > 0) & (length > 0)
        if on.any():
            step = _core.jacobian_baseline_actions(seq, length.astype(np.int32), self.baseline.options)
            out[on] = np.asarray(step)[on]
            self.escaped += int(on.sum())
            if self.retreat > 0:
                self._retreat(own, on & (error > KEEP), out)
        self._left = np.maximum(self._left - 1, 0)
        return out

    def _retreat(self, own: np.ndarray, on: np.ndarray, out: np.ndarray) -> None:
        """The escaping arms (``on``) whose last action was held step toward home in ``out``."""
        q = own[..., _JOINTS:_JOINTS + 6].astype(np.float64)
        held = on & (joint_motion(own) < HELD)
        if held.any():
            d = (self.home - q[held] + np.pi) % (2 * np.pi) - np.pi   # the shorter way round
            out[held] = d / np.maximum(np.abs(d).max(-1, keepdims=True) / self.retreat, 1.0)
            self.retreats += int(held.sum())


def _norm(d: np.ndarray) -> np.ndarray:
    """The Euclidean norm over the last axis, in d's precision (np.linalg.norm's sum, without its
    overhead on small arrays)."""
    return np.sqrt(np.add.reduce(d * d, axis=-1))


def forget(planner) -> None:
    """Calls ``reset()`` on ``planner`` and on every planner it wraps (the ``planner`` chain of
    :class:`armada.Shielded`, :class:`armada.Homing`, :class:`Escape`) that has one, so that a
    new batch of episodes starts with no memory of the last (``evaluate`` does so at each chunk)."""
    while planner is not None:
        if callable(getattr(planner, "reset", None)):
            planner.reset()
        planner = getattr(planner, "planner", None)


__all__ = ["Escape", "forget", "NEW_TASK_JUMP", "ARRIVED", "HELD", "KEEP"]
