"""``armada/MultiArm-v0``: the whole team as one Gymnasium agent with a joint action."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._common import (check_render_mode, draw_env, fresh_seed, info_of, observation_bound, observation_space,
                      real_actions, single_env)


class MultiArmEnv(gym.Env):
    """One multi-arm reaching env: the team is a single agent.

    Observation: ``{"sequence": (A, A, 107) float32, "length": (A,) int32}`` with A arm slots
    (see :class:`armada.VecEnv`). Action: ``Box(-1, 1, (A * 6,))``, arm a's joint step at
    ``[6 a, 6 a + 6)``. Reward: the mean of the arms' rewards. ``info`` holds the per-arm
    collision and reach flags, position and orientation errors, rewards and ``success``.

    Args:
        num_arms: arms per task when sampling online (ignored with ``tasks``).
        tasks: a :class:`armada.TaskSet` (or its path), or None to sample tasks online.
        config: env config (see :class:`armada.VecEnv`).
        mode: "static" or "dynamic" for online sampling.
        render_mode: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, num_arms: int = 2, tasks=None, config=None, mode: str = "static",
                 render_mode: str | None = None):
        check_render_mode(render_mode)
        self.config, self.tasks, self.core = single_env(num_arms, tasks, config, mode)
        self.max_arms = self.core.max_arms
        A = self.max_arms
        self.observation_space = observation_space(A, observation_bound(self.config))
        limit = self.config.action_limit
        self.action_space = spaces.Box(-limit, limit, (A * 6,), np.float32)
        self.render_mode = render_mode
        self.renderer = None
        self._done = True

    def _observation(self) -> dict:
        return {"sequence": np.array(self.core.observations[0]), "length": np.array(self.core.lengths[0])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.core.reset(int(seed) if seed is not None else fresh_seed(self.np_random))
        self._done = False
        return self._observation(), info_of(self.core, 0)

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        a = real_actions(action, (1, self.max_arms, 6))
        self.core.step(a)
        n = int(self.core.num_arms[0])
        reward = float(self.core.rewards[0, :n].mean())
        terminated, truncated = bool(self.core.terminated[0]), bool(self.core.truncated[0])
        self._done = terminated or truncated
        return self._observation(), reward, terminated, truncated, info_of(self.core, 0)

    @property
    def state(self) -> dict:
        """World-frame state of the team: joint_positions (n, 6), ee_poses, target_poses,
        base_poses (n, 7)."""
        n = int(self.core.num_arms[0])
        return {"joint_positions": np.array(self.core.joint_positions[0, :n]),
                "ee_poses": np.array(self.core.ee_poses[0, :n]),
                "target_poses": np.array(self.core.target_poses[0, :n]),
                "base_poses": np.array(self.core.base_poses[0, :n])}

    def render(self):
        return draw_env(self) if self.render_mode == "rgb_array" else None
