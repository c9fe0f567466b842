"""Deadlocks in a team's episodes, named from the observations (issue 30, item 5).

A **deadlock** is two or more arms that have stopped each other: each is *held* (its joints moved
less than ``stopped`` rad since the previous step, and it is not within the env's tolerance of
its target) for at least ``hold`` consecutive steps, and each is *near* another such arm (the
chains of their link reference points, the observation's 10 link positions joined in order, come
within ``near`` m of each other). An arm waiting at its own target is not held: the arm it blocks
is stuck, but not in a deadlock, as the arm at its target is free to move.

:class:`DeadlockWatch` follows every env of a :class:`armada.VecEnv` through its episodes from
what the env returns at each step (observations and info), so it sees any planner's episodes and
needs nothing from the planner. :func:`armada.run_episodes` (and so :func:`armada.evaluate`) runs
one and reports, per task, ``deadlock_steps`` (the steps at which a deadlock stood),
``deadlock_at_end`` (whether one stood at the episode's last step: a time-out that a deadlock
ends) and ``held_at_end`` (whether any arm had been held for ``hold`` steps at the last step,
deadlocked or not: an arm that a neighbour at its own target, or the arm itself, keeps from
moving).

The link chain stands for the links' capsules (radii of 5-8 cm on the UR5), so ``near`` = 0.25 m
holds arms whose surfaces are within about 10 cm of each other, the shipped filter's yield
distance.
"""

from __future__ import annotations

import numpy as np

from .envs import OBSERVATION_LAYOUT, OBSERVATION_SIZE, joint_motion, own_elements

JOINTS, LINKS = OBSERVATION_LAYOUT["joints"], OBSERVATION_LAYOUT["links"]
#: Link reference points per observation element.
LINK_COUNT = 10


def _chain_distance(a: np.ndarray, b: np.ndarray) -> float:
    """The smallest distance between the polylines through points a (n, 3) and b (m, 3)."""
    p0, p1 = a[:-1, None, :], a[1:, None, :]
    q0, q1 = b[None, :-1, :], b[None, 1:, :]
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a11 = (d1 * d1).sum(-1)
    a22 = (d2 * d2).sum(-1)
    a12 = (d1 * d2).sum(-1)
    b1 = (d1 * r).sum(-1)
    b2 = (d2 * r).sum(-1)
    den = a11 * a22 - a12 * a12
    safe = np.maximum(den, 1e-12)
    s = np.where(den > 1e-12, np.clip((a12 * b2 - a22 * b1) / safe, 0, 1), 0.0)
    t = np.clip((a12 * s + b2) / np.maximum(a22, 1e-12), 0, 1)
    s = np.clip((a12 * t - b1) / np.maximum(a11, 1e-12), 0, 1)
    gap = p0 + d1 * s[..., None] - (q0 + d2 * t[..., None])
    return float(np.sqrt((gap * gap).sum(-1).min()))


class DeadlockWatch:
    """Follows the envs of a :class:`armada.VecEnv` and counts the steps at which a deadlock stands
    (module docstring).

    Args:
        num_envs: the envs followed.
        hold: consecutive held steps before an arm counts (>= 1).
        stopped: joint motion (rad, > 0) since the previous step below which an arm is held (the
            filter's ``yield_stopped``).
        near: distance (m, > 0) of two held arms' link chains within which they hold each other.

    Call :meth:`update` after every ``env.step`` and :meth:`end` when an env's episode has ended
    (before its next ``update``); ``steps``, ``standing`` and ``held`` (some arm held for ``hold``
    steps at the latest step) are per env.
    """

    def __init__(self, num_envs: int, hold: int = 20, stopped: float = 1e-3, near: float = 0.25):
        if int(num_envs) < 1 or int(hold) < 1:
            raise ValueError(f"expected num_envs >= 1 and hold >= 1, got {num_envs} and {hold}")
        if not (np.isfinite(stopped) and stopped > 0 and np.isfinite(near) and near > 0):
            raise ValueError(f"expected stopped > 0 rad and near > 0 m, got {stopped} and {near}")
        self.hold, self.stopped, self.near = int(hold), float(stopped), float(near)
        self.steps = np.zeros(int(num_envs), np.int64)
        self.standing = np.zeros(int(num_envs), bool)
        self.held = np.zeros(int(num_envs), bool)
        self._held = None  # (E, A) consecutive held steps

    def update(self, obs: dict, info: dict, skip=None) -> None:
        """Reads one step's observations and info (``reached``, ``num_arms``). ``skip``: envs whose
        observation starts an episode (a reset after the previous step), left out."""
        seq = np.asarray(obs["sequence"])
        length = np.asarray(obs["length"])
        if seq.ndim != 4 or seq.shape[-1] != OBSERVATION_SIZE or seq.shape[0] != len(self.steps):
            raise ValueError(f"expected sequences shaped ({len(self.steps)}, A, A, {OBSERVATION_SIZE}), got {seq.shape}")
        E, A = length.shape
        if self._held is None or self._held.shape != (E, A):
            self._held = np.zeros((E, A), np.int64)
        own = own_elements(seq, length)  # (E, A, 107)
        held = (length > 0) & (joint_motion(own) < self.stopped) & ~np.asarray(info["reached"], bool)[:, :A]
        if skip is not None:
            held &= ~np.asarray(skip, bool)[:, None]
        self._held = np.where(held, self._held + 1, 0)
        self.standing[:] = False
        self.held[:] = (self._held >= self.hold).any(1)
        for e in np.flatnonzero((self._held >= self.hold).sum(1) >= 2):
            self.standing[e] = self._stands(seq[e], length[e], own[e], self._held[e] >= self.hold)
        self.steps += self.standing

    def _stands(self, seq: np.ndarray, length: np.ndarray, own: np.ndarray, long_held: np.ndarray) -> bool:
        """Whether two long-held arms of one env are near each other (each arm's own sequence holds
        its neighbours in its base frame; a neighbour is found by its joints)."""
        arms = np.flatnonzero(long_held)
        for a in arms:
            mine = seq[a, length[a] - 1, LINKS:LINKS + 3 * LINK_COUNT].reshape(LINK_COUNT, 3)
            for j in range(length[a] - 1):
                q = seq[a, j, JOINTS:JOINTS + 6]
                other = [b for b in arms if b != a and np.array_equal(own[b, JOINTS:JOINTS + 6], q)]
                if other and _chain_distance(mine, seq[a, j, LINKS:LINKS + 3 * LINK_COUNT].reshape(LINK_COUNT, 3)) \
                        < self.near:
                    return True
        return False

    def end(self, e: int) -> tuple[int, bool, bool]:
        """Env ``e``'s episode has ended: its deadlock steps, whether one stood at its last step,
        and whether an arm was held then; the env's counts restart."""
        out = int(self.steps[e]), bool(self.standing[e]), bool(self.held[e])
        self.steps[e] = 0
        self.standing[e] = self.held[e] = False
        if self._held is not None:
            self._held[e] = 0
        return out


__all__ = ["DeadlockWatch"]
