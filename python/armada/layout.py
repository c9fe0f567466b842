"""Random team layouts and collision-free configurations (used by the demo and tests).

The full task generator of paper section 4.1 (targets, difficulty, datasets) is a separate
component; these helpers only place bases and find free configurations.
"""

from __future__ import annotations

import numpy as np

from ._core import ArmModel, CollisionChecker


def random_layout(num_arms: int, rng: np.random.Generator, step: float = 1.0,
                  min_spacing: float = 0.3) -> np.ndarray:
    """Base poses (n, 7) by the paper's random walk: steps U(-step, step)^2 m, every pair more
    than ``min_spacing`` apart, yaw U(0, 2 pi), all bases on the z = 0 plane."""
    if num_arms < 1:
        raise ValueError(f"expected num_arms >= 1, got {num_arms}")
    centres = [np.zeros(2)]
    for _ in range(10000 * num_arms):
        if len(centres) == num_arms:
            break
        c = centres[-1] + rng.uniform(-step, step, size=2)
        if all(np.linalg.norm(c - o) > min_spacing for o in centres):
            centres.append(c)
    else:
        raise RuntimeError(f"could not place {num_arms} bases {min_spacing} m apart")
    yaw = rng.uniform(0, 2 * np.pi, size=num_arms)
    poses = np.zeros((num_arms, 7))
    poses[:, :2] = np.array(centres)
    poses[:, 5] = np.sin(yaw / 2)
    poses[:, 6] = np.cos(yaw / 2)
    return poses


def sample_free_configuration(checker: CollisionChecker, rng: np.random.Generator,
                              spread: float = 1.0, attempts: int = 10000) -> np.ndarray:
    """A collision-free composite configuration (n, 6) near home (each joint within
    +-``spread`` rad), by rejection. Raises RuntimeError when none is found."""
    model: ArmModel = checker.team.model
    n = checker.team.size
    for _ in range(attempts):
        Q = model.home + rng.uniform(-spread, spread, size=(n, model.dof))
        Q = np.clip(Q, model.lower, model.upper)
        if not checker.in_collision(Q):
            return Q
    raise RuntimeError(f"no collision-free configuration found in {attempts} attempts")


__all__ = ["random_layout", "sample_free_configuration"]
