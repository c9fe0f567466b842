"""Planners that need no learning, run through the env like a policy.

:class:`JacobianBaseline` steps every arm toward its own target along its Jacobian (damped least
squares), ignoring the other arms: the env's first real client, and the floor a learned
decentralized policy has to beat.
"""

from __future__ import annotations

import numpy as np

from . import _core


class JacobianBaseline:
    """Each arm independently: dq = gain * J^T (J J^T + damping^2 I)^-1 [dp; w * dr], scaled to
    max_step. Computed in C++ from the observations alone (an arm's own element holds its joints,
    end effector and target in its base frame), batched over every arm of every env.

    Args:
        gain: multiplies the least-squares step (the env's control covers about 0.215 of an
            action per step, so about 4 closes most of the error at once).
        damping: damping of the least-squares solve.
        max_step: largest joint step of an action (rad).
        orientation_weight: weight of orientation error (rad) against position error (m).
    """

    def __init__(self, gain: float = 4.0, damping: float = 0.2, max_step: float = 1.0,
                 orientation_weight: float = 0.5):
        self.options = _core.JacobianBaselineOptions()
        self.options.gain = float(gain)
        self.options.damping = float(damping)
        self.options.max_step = float(max_step)
        self.options.orientation_weight = float(orientation_weight)

    def act(self, observation: dict) -> np.ndarray:
        """Actions (..., 6) for observations {"sequence": (..., S, 107), "length": (...)}: (E, A, 6)
        for a :class:`VecEnv`, (A, 6) for a :class:`MultiArmEnv` (flatten it for that env's
        action), (6,) for one PettingZoo agent."""
        seq = np.asarray(observation["sequence"])
        length = np.asarray(observation["length"])
        if seq.ndim == 2:  # one PettingZoo agent: (S, 107) and length (1,)
            return _core.jacobian_baseline_actions(seq[None], length.reshape(1), self.options)[0]
        return _core.jacobian_baseline_actions(seq, length, self.options)

    def __call__(self, observation: dict) -> np.ndarray:
        """The flat joint action of a :class:`MultiArmEnv` observation, else :meth:`act`."""
        actions = self.act(observation)
        seq = np.asarray(observation["sequence"])
        return actions.reshape(-1) if seq.ndim == 3 else actions


def run_episodes(policy, tasks, config=None, num_envs: int = 16, threads: int = 1, max_episodes: int | None = None,
                 progress: bool = False) -> dict:
    """Runs ``policy.act`` (observations -> (E, A, 6) actions) on every task of a TaskSet once,
    in order, through :class:`armada.VecEnv`. Returns per-task arrays: success, collided (any
    arm), truncated, steps, num_arms, and the summary success rate by arm count."""
    from .envs import VecEnv

    total = len(tasks) if max_episodes is None else min(len(tasks), int(max_episodes))
    num_envs = max(1, min(num_envs, total))
    env = VecEnv(num_envs=num_envs, tasks=tasks, config=config, threads=threads, task_order="sequential")
    obs, info = env.reset(seed=0)
    success = np.zeros(total, bool)
    collided = np.zeros(total, bool)
    truncated = np.zeros(total, bool)
    steps = np.zeros(total, np.int32)
    recorded = np.zeros(total, bool)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit="episode", desc="episodes")
    while not recorded.all():
        obs, _, term, trunc, info = env.step(policy.act(obs))
        # A finished env still reports its episode's task index; sequential order wraps around,
        # so tasks past `total` or already recorded are skipped.
        for e in np.flatnonzero(term | trunc):
            k = int(info["task_index"][e])
            if k < total and not recorded[k]:
                recorded[k] = True
                success[k] = info["success"][e]
                collided[k] = term[e] and not info["success"][e]
                truncated[k] = trunc[e]
                steps[k] = info["episode_steps"][e]
                if bar is not None:
                    bar.update(1)
    if bar is not None:
        bar.close()
    counts = tasks.arm_counts[:total].astype(int)
    by_arms = {int(n): float(success[counts == n].mean()) for n in np.unique(counts)}
    return {"success": success, "collided": collided, "truncated": truncated, "steps": steps, "num_arms": counts,
            "success_rate": float(success.mean()), "success_by_arms": by_arms}
