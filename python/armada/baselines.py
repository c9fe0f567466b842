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


class Homing:
    """A planner whose arms take the Jacobian baseline's step near their targets: each arm whose
    end effector is less than ``radius`` (m) from its target steps toward it by damped least
    squares (:class:`JacobianBaseline`), the others act on ``planner``. Near its target an arm's
    way is short, and its own least-squares step lands on the target where a learned policy may
    wander round it; put the result behind a :class:`armada.SafetyFilter` (:class:`armada.Shielded`)
    to keep the teams' contacts out. Computed in C++ (``home_near_targets``) from the
    observations alone, so it stays decentralized.

    Args:
        planner: an object with ``act(observation) -> actions`` (an :class:`armada.Policy`);
            None for a homing step that only :meth:`apply` serves (the actions given).
        radius: the distance (m) from the target within which an arm homes, >= 0.
        baseline: the :class:`JacobianBaseline` whose step is taken (default: its defaults).

    ``homed`` counts the arm actions replaced.
    """

    def __init__(self, planner, radius: float = 0.05, baseline: "JacobianBaseline | None" = None):
        if planner is not None and not hasattr(planner, "act"):
            raise TypeError(f"expected a planner with act(observation), got {type(planner).__name__}")
        if not (np.isfinite(radius) and radius >= 0):
            raise ValueError(f"expected a homing radius >= 0 m, got {radius}")
        self.planner = planner
        self.radius = float(radius)
        self.baseline = baseline or JacobianBaseline()
        self.label = getattr(planner, "label", type(planner).__name__) + Homing.describe(self.radius)
        self.homed = 0

    @staticmethod
    def describe(radius: float) -> str:
        """", homing within 5 cm": the label part of a homing radius (m)."""
        return f", homing within {radius * 100:g} cm"

    def act(self, observation: dict) -> np.ndarray:
        """The planner's actions for ``observation``, with the arms near their targets homing."""
        if self.planner is None:
            raise TypeError("this Homing wraps no planner: give it the actions (apply)")
        return self.apply(observation, self.planner.act(observation))

    def apply(self, observation: dict, actions) -> np.ndarray:
        """``actions`` (any planner's, shaped as :meth:`act`'s) with the arms near their targets
        taking the baseline's step instead (what :meth:`act` does to the planner's)."""
        seq = np.asarray(observation["sequence"])
        length = np.asarray(observation["length"])
        if seq.ndim == 2:  # one PettingZoo agent
            out, homed = _core.home_near_targets(seq[None], length.reshape(1), np.asarray(actions).reshape(1, 6),
                                                 self.radius, self.baseline.options)
            self.homed += homed
            return out[0]
        out, homed = _core.home_near_targets(seq, length, actions, self.radius, self.baseline.options)
        self.homed += homed
        return out


class ReplanningBiRRT:
    """The paper's BiRRT baseline (section 5) as a planner for :class:`armada.VecEnv`: for each env,
    plan from the arms' current configuration to the configuration of the current targets
    (for dynamic tasks, the current point of goal -> goal_end), execute the whole plan through
    the env, then plan again from wherever the arms are. A static task is planned once; a failed
    plan holds the arms still for a step and tries again (the planner's random stream moves on).

    ``compute_time`` (per env, seconds) accumulates the planning time of the current episode and
    ``last_episode_time`` keeps that of each env's previous episode.

    Args:
        backend, max_iterations, resolution, range, seed: BiRRT options (see :class:`armada.BiRRT`).
        config: the env config (for the path -> action conversion; must match the env's).
        max_step: largest joint step of an action.
    """

    uses_env = True
    """:func:`run_episodes` passes the env itself to :meth:`act`."""

    def __init__(self, backend: str = "native", max_iterations: int = 4000, resolution: float = 0.05,
                 range: float = 1.0, seed: int = 0, config=None, max_step: float = 0.5):
        from .envs import load_env_config
        self.options = dict(backend=backend, max_iterations=int(max_iterations), resolution=float(resolution),
                            range=float(range))
        self.seed = int(seed)
        self.config = load_env_config(config)
        self.max_step = float(max_step)
        self._queues: dict[int, list] = {}
        self._planners: dict[int, tuple] = {}
        self.compute_time = None
        self.last_episode_time = None

    def _planner(self, e: int, base_poses: np.ndarray):
        key = base_poses.tobytes()
        cached = self._planners.get(e)
        if cached is None or cached[0] != key:
            self.seed += 1
            cached = (key, _core.BiRRT(_core.Team(base_poses), seed=self.seed, **self.options))
            self._planners[e] = cached
        return cached[1]

    def act(self, env) -> np.ndarray:
        """Actions (E, A, 6) for the env's current state (the VecEnv itself is the input: the
        planner needs configurations, which observations hold only in arm frames)."""
        core = env.core
        E, A = core.num_envs, core.max_arms
        if self.compute_time is None or len(self.compute_time) != E:
            self.compute_time = np.zeros(E)
            self.last_episode_time = np.zeros(E)
        actions = np.zeros((E, A, 6))
        q, goal, bases = core.joint_positions, core.goal_configurations, core.base_poses
        steps, num_arms = core.episode_steps, core.num_arms
        done = core.terminated | core.truncated
        for e in range(E):
            if done[e]:
                continue  # the env resets on this step and ignores the action
            n = int(num_arms[e])
            if steps[e] == 0:  # a new episode: forget the old plan
                self.last_episode_time[e] = self.compute_time[e]
                self.compute_time[e] = 0.0
                self._queues[e] = []
            queue = self._queues.setdefault(e, [])
            if not queue:
                r = self._planner(e, np.array(bases[e, :n])).plan(np.array(q[e, :n]), np.array(goal[e, :n]))
                self.compute_time[e] += r.time
                if r.success:
                    queue.extend(_core.path_to_actions(r.path, angle_tolerance=0.01, max_step=self.max_step,
                                                       config=self.config))
            if queue:
                actions[e, :n] = queue.pop(0)
        return actions
