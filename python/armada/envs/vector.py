"""``armada.VecEnv``: many multi-arm envs stepped together in C++ (Gymnasium 1.x vector API)."""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import _core
from ._common import (action_space, check_render_mode, draw_env, fresh_seed, info_from, load_env_config,
                      observation_bound, observation_space, real_actions, task_source)


class VecEnv(VectorEnv):
    """A batch of multi-arm reaching envs stepped in C++ on a thread pool, with the GIL released.

    Every env holds its own team (1 to ``max_arms`` arms). Observations are a dict:

    - ``"sequence"``: float32 ``(num_envs, max_arms, max_arms, 107)``: arm slot a's neighbour
      sequence (the observing arm last, zero padding after ``length`` elements);
    - ``"length"``: int32 ``(num_envs, max_arms)``: each slot's sequence length, 0 for slots past
      the env's arm count.

    Actions are ``(num_envs, max_arms, 6)`` joint steps in rad (slots past an env's arm count are
    ignored). ``rewards`` is the mean over an env's arms; per-arm rewards, collision and reach
    flags, errors and success are in ``infos``. Autoreset is Gymnasium's NEXT_STEP: the step after
    an env finishes returns its new episode's first observation with reward 0 and no done flags.

    Args:
        num_envs: envs stepped together.
        tasks: a :class:`armada.TaskSet` (or its path); None samples tasks online from ``arms``
            and ``mode``.
        config: env config: None (paper defaults), a preset name ("default", "curriculum"), a
            YAML path, a dict of overrides or an :class:`armada.EnvConfig`.
        arms: arm count (int) or (min, max) for online sampling.
        mode: "static" or "dynamic" for online sampling.
        max_arms: arm slots per env (default: the largest team the tasks hold).
        threads: C++ threads (the caller included).
        task_order: "random" (each env draws from its own seeded stream) or "sequential"
            (tasks 0, 1, 2, ... in env order; for evaluation).
        copy: return copies of the C++ buffers (True) or views that the next call overwrites.
        render_mode: None or "rgb_array" (render() draws every env).
        num_arms: a fixed team size for online sampling (overrides ``arms``), as
            :class:`MultiArmEnv` takes it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, num_envs: int = 1, tasks=None, config=None, arms=(1, 4), mode: str = "static",
                 max_arms: int | None = None, threads: int = 1, task_order: str = "random", copy: bool = True,
                 render_mode: str | None = None, num_arms: int | None = None):
        if num_arms is not None:  # the single env's name for a fixed team size (gymnasium.make_vec)
            arms = int(num_arms)
        if task_order not in ("random", "sequential"):
            raise ValueError(f"expected task_order 'random' or 'sequential', got {task_order!r}")
        check_render_mode(render_mode)
        if int(num_envs) < 1:
            raise ValueError(f"expected num_envs >= 1, got {num_envs}")
        self.config = load_env_config(config)
        self.tasks = task_source(tasks, arms, mode)
        self.core = _core.BatchedEnv(self.config, self.tasks, num_envs=int(num_envs), max_arms=int(max_arms or 0),
                                     threads=int(threads), autoreset=True, sequential=task_order == "sequential")
        self.num_envs = int(num_envs)
        self.max_arms = self.core.max_arms
        self.render_mode = render_mode
        self.copy = copy
        self.single_observation_space = observation_space(self.max_arms, observation_bound(self.config))
        self.single_action_space = action_space(self.max_arms, self.config.action_limit)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._started = False
        self.renderer = None

    def _outputs(self):
        """The observation and info of the latest reset or step (one call into C++ for every
        buffer: copies, or views with copy=False), and the raw outputs."""
        out = self.core.outputs(self.copy)
        return {"sequence": out["observations"], "length": out["lengths"]}, info_from(out), out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Resets every env. Env e's task stream is seeded from (seed, e); with no seed, from
        this env's ``np_random`` (itself seeded by the first seed given, else by OS entropy)."""
        super().reset(seed=seed)
        if seed is None:
            seed = fresh_seed(self.np_random)
        self.core.reset(int(seed))
        self._started = True
        observation, info, _ = self._outputs()
        return observation, info

    def step(self, actions):
        """Steps every env with ``actions`` (num_envs, max_arms, 6); a flat (num_envs,
        max_arms * 6) array is accepted too."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = real_actions(actions)
        if a.ndim == 2 and a.shape == (self.num_envs, self.max_arms * 6):
            a = a.reshape(self.num_envs, self.max_arms, 6)
        self.core.step(a)
        observation, info, out = self._outputs()
        rewards = out["rewards"].sum(axis=1) / np.maximum(out["num_arms"], 1)
        # The done flags are always copies (as Gymnasium's vector envs return them).
        terminated, truncated = out["terminated"], out["truncated"]
        if not self.copy:
            terminated, truncated = terminated.copy(), truncated.copy()
        return observation, rewards, terminated, truncated, info

    # -- state for baselines, planners and plots ------------------------------------------------
    @property
    def state(self) -> dict:
        """World-frame state copies: joint_positions (E, A, 6), ee_poses, target_poses and
        base_poses (E, A, 7), goal_configurations (E, A, 6: the configuration whose end effectors
        are the current targets), num_arms (E,)."""
        return {"joint_positions": np.array(self.core.joint_positions), "ee_poses": np.array(self.core.ee_poses),
                "goal_configurations": np.array(self.core.goal_configurations),
                "target_poses": np.array(self.core.target_poses), "base_poses": np.array(self.core.base_poses),
                "num_arms": np.array(self.core.num_arms)}

    @property
    def curriculum_level(self) -> int | None:
        """The curriculum level in force (None when the config's curriculum is off)."""
        return self.core.curriculum_level

    def render(self):
        """RGB frames (H, W, 3) uint8, one per env, when render_mode is "rgb_array"."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(draw_env(self, e) for e in range(self.num_envs))
