"""The multi-arm environment (paper sections 4.2-4.3) in three front ends over one C++ core:

- :class:`VecEnv`: many envs stepped together (Gymnasium 1.x vector API, NEXT_STEP autoreset);
- :class:`MultiArmEnv`: one env, the team as a single agent, registered as ``armada/MultiArm-v0``;
- :func:`parallel_env`: a PettingZoo ParallelEnv with every arm as an agent.

Observation layout. Each arm observes a sequence over the arms whose bases lie within 1.7 m
of its own, sorted by decreasing base distance so the observing arm is last. Every element is
107 float32 in the observing arm's base frame (quaternions xyzw, w >= 0):

======  ====  ============================================
offset  size  content
======  ====  ============================================
0       6     joint positions at t-1 (rad)
6       6     joint positions at t
12      7     end-effector pose at t-1
19      7     end-effector pose at t
26      7     target end-effector pose at t-1
33      7     target end-effector pose at t
40      30    10 link positions at t-1
70      30    10 link positions at t
100     7     base pose
======  ====  ============================================

Sequences are zero-padded to the arm-slot count and come with their lengths; after a reset,
t-1 repeats t.
"""

import gymnasium as gym

from ._common import (OBSERVATION_LAYOUT, OBSERVATION_SIZE, config_dir, joint_motion, load_env_config,  # noqa: F401
                      own_elements)
from .parallel import MultiArmParallelEnv, parallel_env  # noqa: F401
from .team import MultiArmEnv  # noqa: F401
from .vector import VecEnv  # noqa: F401

ENV_ID = "armada/MultiArm-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="armada.envs.team:MultiArmEnv",
                 vector_entry_point="armada.envs.vector:VecEnv", max_episode_steps=None)


def make_env(num_envs: int | None = None, **kwargs):
    """A :class:`MultiArmEnv` (num_envs None) or a :class:`VecEnv` of ``num_envs`` envs; the
    keyword arguments go to the chosen class."""
    if num_envs is None:
        return MultiArmEnv(**kwargs)
    return VecEnv(num_envs=num_envs, **kwargs)


__all__ = ["VecEnv", "MultiArmEnv", "MultiArmParallelEnv", "parallel_env", "make_env", "load_env_config",
           "config_dir", "OBSERVATION_SIZE", "OBSERVATION_LAYOUT", "own_elements", "joint_motion",
           "ENV_ID"]
