"""A PettingZoo ParallelEnv with every arm as an agent (the paper's decentralized view)."""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ._common import (OBSERVATION_SIZE, check_render_mode, draw_env, fresh_seed, observation_bound, real_actions,
                      single_env)


class MultiArmParallelEnv(ParallelEnv):
    """Arms as agents ``"arm_0"``, ``"arm_1"``, ...; each observes its own neighbour sequence.

    Per agent: observation ``{"sequence": (A, 107) float32, "length": (1,) int32}``, action
    ``Box(-1, 1, (6,))`` (rad), reward that arm's reward, info its collision / reach flags and
    errors plus the team's ``success``. All agents finish together: when the episode terminates
    (a collision, or every arm within tolerance) or is truncated, ``agents`` becomes empty.
    A task source with varying team sizes uses the first n of ``possible_agents``.
    """

    metadata = {"name": "armada_multi_arm_v0", "render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, num_arms: int = 2, tasks=None, config=None, mode: str = "static",
                 render_mode: str | None = None):
        check_render_mode(render_mode)
        self.config, self.tasks, self.core = single_env(num_arms, tasks, config, mode)
        self.max_arms = self.core.max_arms
        self.possible_agents = [f"arm_{i}" for i in range(self.max_arms)]
        self.agents = []
        self.render_mode = render_mode
        self.renderer = None
        self._rng = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        bound = observation_bound(self.config)
        return spaces.Dict({
            "sequence": spaces.Box(-bound, bound, (self.max_arms, OBSERVATION_SIZE), np.float32),
            "length": spaces.Box(0, self.max_arms, (1,), np.int32),
        })

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        limit = self.config.action_limit
        return spaces.Box(-limit, limit, (6,), np.float32)

    def _observations(self) -> dict:
        seq, length = self.core.observations[0], self.core.lengths[0]
        return {a: {"sequence": np.array(seq[i]), "length": np.array(length[i:i + 1])}
                for i, a in enumerate(self.agents)}

    def _infos(self) -> dict:
        c = self.core
        success = bool(c.success[0])
        return {a: {"collided": bool(c.collided[0, i]), "reached": bool(c.reached[0, i]),
                    "position_error": float(c.position_error[0, i]),
                    "orientation_error": float(c.orientation_error[0, i]), "success": success}
                for i, a in enumerate(self.agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.core.reset(int(seed) if seed is not None else fresh_seed(self._rng))
        self.agents = self.possible_agents[:int(self.core.num_arms[0])]
        return self._observations(), self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        a = np.zeros((1, self.max_arms, 6))
        for i, agent in enumerate(self.agents):
            if agent in actions and actions[agent] is not None:
                a[0, i] = real_actions(actions[agent], (6,))
        self.core.step(a)
        observations, infos = self._observations(), self._infos()
        rewards = {agent: float(self.core.rewards[0, i]) for i, agent in enumerate(self.agents)}
        terminated, truncated = bool(self.core.terminated[0]), bool(self.core.truncated[0])
        terminations = {agent: terminated for agent in self.agents}
        truncations = {agent: truncated for agent in self.agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        return draw_env(self) if self.render_mode == "rgb_array" else None

    def close(self):
        pass


def parallel_env(num_arms: int = 2, tasks=None, config=None, mode: str = "static",
                 render_mode: str | None = None) -> MultiArmParallelEnv:
    """The PettingZoo parallel env (see :class:`MultiArmParallelEnv`)."""
    return MultiArmParallelEnv(num_arms=num_arms, tasks=tasks, config=config, mode=mode, render_mode=render_mode)
