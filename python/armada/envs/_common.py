"""Pieces shared by the three env front ends: config and task-source resolution, spaces."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from gymnasium import spaces

from .. import _core
from ..tasks import TaskSet, arm_range

#: Floats per element of an arm's observation sequence (see ``armada.envs`` for the layout).
OBSERVATION_SIZE = 107
#: Offset of each field of an observation element (armada/env/observation.hpp): joints at t-1
#: and t (6 each), end-effector and target poses at t-1 and t (7 each), the 10 link positions at
#: t-1 and t (30 each), the base pose (7).
OBSERVATION_LAYOUT = {"joints_prev": 0, "joints": 6, "ee_prev": 12, "ee": 19, "target_prev": 26, "target": 33,
                      "links_prev": 40, "links": 70, "base": 100}


def own_elements(sequence: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Each arm's own element of VecEnv observations (the last of its sequence): (E, A, 107) from
    sequences (E, A, S, 107) and lengths (E, A); an arm of length 0 gets its first (padding) element."""
    E, A = np.shape(length)
    return sequence[np.arange(E)[:, None], np.arange(A)[None, :], np.maximum(np.asarray(length) - 1, 0)]


def joint_motion(own: np.ndarray) -> np.ndarray:
    """Each element's largest joint motion (rad) since t-1, from its joints at t and t-1: (...)
    from elements (..., 107), as :func:`own_elements` gives them."""
    joints, before = OBSERVATION_LAYOUT["joints"], OBSERVATION_LAYOUT["joints_prev"]
    return np.abs(own[..., joints:joints + 6].astype(np.float64) - own[..., before:before + 6]).max(-1)


def config_dir() -> Path:
    """The directory of the shipped YAML configs (in the wheel, or the source tree's configs/)."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "configs", here.parent.parent / "configs"):
        if (candidate / "env").is_dir():
            return candidate
    raise FileNotFoundError("armada's configs directory was not found next to the package")


def load_env_config(config=None) -> _core.EnvConfig:
    """An :class:`EnvConfig` from None (the defaults), an EnvConfig, a dict of overrides, a YAML
    path, or the name of a shipped preset in configs/env/ ("default", "curriculum")."""
    if config is None:
        return _core.EnvConfig()
    if isinstance(config, _core.EnvConfig):
        return config
    if isinstance(config, dict):
        import yaml
        return _core.EnvConfig.from_yaml_string(yaml.safe_dump(config))
    if isinstance(config, (str, os.PathLike)):
        path = Path(config)
        if not path.suffix and not path.exists():
            path = config_dir() / "env" / f"{config}.yaml"
        if not path.exists():
            raise FileNotFoundError(f"expected an env config file or preset name, got {config!r}")
        return _core.EnvConfig.from_yaml_file(str(path))
    raise TypeError(f"expected config as None, EnvConfig, dict or a path, got {type(config).__name__}")


def task_source(tasks=None, arms=(1, 4), mode: str = "static"):
    """A C++ task source: a TaskSet (or a path TaskSet.load reads), or, for None, the online
    sampler with ``arms`` (int or (min, max)) and ``mode`` ("static" or "dynamic")."""
    if tasks is None:
        if mode not in ("static", "dynamic"):
            raise ValueError(f"expected mode 'static' or 'dynamic', got {mode!r}")
        lo, hi = arm_range(arms)
        return _core.TaskSamplerSource(lo, hi, mode == "dynamic")
    if isinstance(tasks, (str, os.PathLike)):
        tasks = TaskSet.load(str(tasks))
    if isinstance(tasks, TaskSet):
        return tasks.to_source()
    if isinstance(tasks, _core.TaskSource):
        return tasks
    raise TypeError(f"expected tasks as a TaskSet, a task file path or None, got {type(tasks).__name__}")


def observation_bound(config) -> float:
    """A bound on every observation value: joint angles are within 2 pi, and every position is
    within the observation radius plus two arm reaches of the observing base."""
    return float(max(7.0, config.observation_radius + 3.0))


def observation_space(max_arms: int, bound: float) -> spaces.Dict:
    """One env's observation: every arm slot's sequence (A, A, 107) and its length (A,)."""
    return spaces.Dict({
        "sequence": spaces.Box(-bound, bound, (max_arms, max_arms, OBSERVATION_SIZE), np.float32),
        "length": spaces.Box(0, max_arms, (max_arms,), np.int32),
    })


def action_space(max_arms: int, limit: float) -> spaces.Box:
    """One env's action: a joint step per arm slot (A, 6) in rad."""
    return spaces.Box(-limit, limit, (max_arms, 6), np.float32)


def info_from(out: dict) -> dict:
    """The per-step info dict from buffers by their BatchedEnv names (``BatchedEnv.outputs()``, or
    :func:`info_of`'s rows of them)."""
    return {
        "num_arms": out["num_arms"],
        "arm_mask": out["lengths"] > 0,
        "collided": out["collided"],
        "reached": out["reached"],
        "position_error": out["position_error"],
        "orientation_error": out["orientation_error"],
        "arm_rewards": out["rewards"],
        "success": out["success"],
        "episode_steps": out["episode_steps"],
        "task_index": out["task_keys"],
    }


def info_of(core, index=slice(None), copy=True) -> dict:
    """Per-step info arrays of the batched env (rows ``index``), read buffer by buffer."""
    take = (lambda a: np.array(a[index])) if copy else (lambda a: a[index])
    names = ("num_arms", "lengths", "collided", "reached", "position_error", "orientation_error", "rewards",
             "success", "episode_steps", "task_keys")
    return info_from({name: take(getattr(core, name)) for name in names})


def real_actions(actions, shape=None) -> np.ndarray:
    """``actions`` as float64 (reshaped to ``shape`` when given). Complex values are refused with
    TypeError (a cast would drop their imaginary part), as is anything that is not numbers."""
    a = np.asarray(actions)
    if np.iscomplexobj(a):
        raise TypeError("expected real-valued actions, got complex values")
    try:
        a = a.astype(np.float64, copy=False)
    except (TypeError, ValueError) as e:
        raise TypeError(f"expected actions as numbers, got {a.dtype}: {e}") from None
    if shape is not None:
        try:
            a = a.reshape(shape)
        except ValueError:
            raise ValueError(f"expected actions of shape {shape}, got {a.shape}") from None
    return a


def fresh_seed(rng: np.random.Generator | None = None) -> int:
    """A 63-bit seed from ``rng`` (or from OS entropy)."""
    rng = rng if rng is not None else np.random.default_rng()
    return int(rng.integers(0, 2**63 - 1))


def check_render_mode(render_mode) -> None:
    """Raises ValueError unless render_mode is None or "rgb_array"."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"expected render_mode None or 'rgb_array', got {render_mode!r}")


def single_env(num_arms, tasks, config, mode):
    """The config, task source and one-env batched core (no autoreset) of the single-env front
    ends (the team env and the PettingZoo env)."""
    cfg = load_env_config(config)
    source = task_source(tasks, int(num_arms), mode)
    return cfg, source, _core.BatchedEnv(cfg, source, num_envs=1, threads=1, autoreset=False)


def draw_env(owner, e: int = 0):
    """An RGB frame of env e of ``owner.core``, drawn by the owner's renderer (made on first use)."""
    from ..render import Renderer
    if getattr(owner, "renderer", None) is None:
        owner.renderer = Renderer()
    c = owner.core
    n = int(c.num_arms[e])
    return owner.renderer.draw_team(c.base_poses[e, :n], c.joint_positions[e, :n], c.target_poses[e, :n],
                                     c.collided[e, :n])
