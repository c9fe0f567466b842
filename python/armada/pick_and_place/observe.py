"""The planner's observation of a team whose joints something else moves (the physics).

:class:`TeamObserver` writes the elements of ``armada/observation.hpp`` (the env's layout: per
arm, a sequence over the arms within the observation radius, farthest first and the observing
arm last) from joint positions and target poses, so that the shipped planner can drive arms
that PyBullet simulates. ``tests/python/test_pick_and_place.py`` checks it against the env's own
observations.
"""

from __future__ import annotations

import numpy as np

from .._core import ArmModel
from .scene import matrix_quat, pose_transform

ELEMENT = 107
LINKS = 10


def _in_frame(inv: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Pose row of T in the frame whose inverse is ``inv`` (quaternion with w >= 0)."""
    A = inv @ T
    return np.concatenate([A[:3, 3], matrix_quat(A[:3, :3])])


class TeamObserver:
    """Observations of a fixed team of UR5 arms (bases as pose rows), as the env makes them."""

    def __init__(self, base_poses, radius: float = 1.7, model: ArmModel | None = None):
        self.model = model or ArmModel.ur5()
        self.bases = [pose_transform(b) for b in np.asarray(base_poses, dtype=float)]
        self.base_rows = np.asarray(base_poses, dtype=float)
        self.inv = [np.linalg.inv(b) for b in self.bases]
        n = len(self.bases)
        self.n = n
        self.neighbours = []
        for i in range(n):
            d = [(float(np.linalg.norm(self.bases[j][:3, 3] - self.bases[i][:3, 3])), j) for j in range(n) if j != i]
            d = [x for x in d if x[0] <= radius]
            d.sort(key=lambda x: (-x[0], x[1]))
            self.neighbours.append([j for _, j in d] + [i])
        self._prev = None

    def state(self, q: np.ndarray, targets: np.ndarray):
        """Per-arm world end-effector transforms, link positions (n, 10, 3) and target transforms."""
        q = np.asarray(q, dtype=float)
        ee = [pose_transform(self.model.ee_pose(q[i], self.base_rows[i])) for i in range(self.n)]
        links = np.stack([self.model.link_positions(q[i], self.base_rows[i]) for i in range(self.n)])
        tg = [pose_transform(t) for t in np.asarray(targets, dtype=float)]
        return q.copy(), ee, links, tg

    def reset(self, q: np.ndarray, targets: np.ndarray) -> dict:
        """The observation after a reset: t - 1 repeats t."""
        self._prev = self.state(q, targets)
        return self.observe(q, targets, advance=False)

    def observe(self, q: np.ndarray, targets: np.ndarray, advance: bool = True) -> dict:
        """The observation {"sequence": (n, n, 107), "length": (n,)} at joint positions q (n, 6)
        and target poses (n, 7); with ``advance``, the previous call's state is t - 1."""
        now = self.state(q, targets)
        prev = self._prev if self._prev is not None else now
        seq = np.zeros((self.n, self.n, ELEMENT), np.float32)
        length = np.zeros(self.n, np.int32)
        for i in range(self.n):
            inv = self.inv[i]
            length[i] = len(self.neighbours[i])
            for k, j in enumerate(self.neighbours[i]):
                e = seq[i, k]
                e[0:6], e[6:12] = prev[0][j], now[0][j]
                e[12:19], e[19:26] = _in_frame(inv, prev[1][j]), _in_frame(inv, now[1][j])
                e[26:33], e[33:40] = _in_frame(inv, prev[3][j]), _in_frame(inv, now[3][j])
                e[40:70] = (prev[2][j] @ inv[:3, :3].T + inv[:3, 3]).reshape(-1)
                e[70:100] = (now[2][j] @ inv[:3, :3].T + inv[:3, 3]).reshape(-1)
                e[100:107] = _in_frame(inv, self.bases[j])
        if advance:
            self._prev = now
        return {"sequence": seq, "length": length}
