"""Planners that need no learning, run through the env like a policy.

:class:`JacobianBaseline` steps every arm toward its own target along its Jacobian (damped least
squares), ignoring the other arms: the env's first real client, and the floor a learned
decentralized policy has to beat.
"""

from __future__ import annotations

import time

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


def run_episodes(policy, tasks, config=None, num_envs: int = 16, threads: int = 1, max_episodes: int | None = None,
                 progress: bool = False, visited: int = 0, seed: int = 0, recent: int = 0,
                 recent_window: int = 20) -> dict:
    """Runs ``policy`` on every task of a TaskSet once, in order, through :class:`armada.VecEnv`.
    ``policy.act(obs)`` maps observations to (E, A, 6) actions; a planner that needs the env's
    state instead (``uses_env = True``, as :class:`ReplanningBiRRT`) gets ``act(env)`` and reports
    its own per-env ``compute_time``.

    Returns per-task arrays: success, collided (any arm), truncated, steps, num_arms,
    arm_success (the share of the task's arms at their targets and in no collision at the end;
    a collision ends the episode for every arm, as the env does) and compute_time (seconds: for
    an observation policy, the time of each batched ``act`` call shared among the envs in
    proportion to their arm counts, summed over the episode's steps),
    the summary success rate by arm count, and ``collision_queries``: the env's collision
    queries (``checks``), how many of them ran an exact polytope test (``exact``) and how many a
    GJK search (``gjk``).

    With ``visited`` > 0 it also returns ``visited``: per task, an array (k, num_arms, 6) of up
    to ``visited`` joint configurations the episode passed through, drawn without replacement
    (``seed``) from its steps before the end (a colliding episode's last state is left out), and
    ``recent`` more from its last ``recent_window`` of those steps (where it collided or stalled),
    for labelling the states a policy visits with the expert (DAgger)."""
    from .envs import VecEnv

    total = len(tasks) if max_episodes is None else min(len(tasks), int(max_episodes))
    num_envs = max(1, min(num_envs, total))
    env = VecEnv(num_envs=num_envs, tasks=tasks, config=config, threads=threads, task_order="sequential")
    obs, info = env.reset(seed=0)
    uses_env = bool(getattr(policy, "uses_env", False))
    success = np.zeros(total, bool)
    collided = np.zeros(total, bool)
    truncated = np.zeros(total, bool)
    arm_success = np.zeros(total)
    steps = np.zeros(total, np.int32)
    compute_time = np.zeros(total)
    recorded = np.zeros(total, bool)
    episode_time = np.zeros(num_envs)
    fresh = np.zeros(num_envs, bool)  # reset on this step (its action is ignored)
    visited, recent = int(visited), int(recent)
    if visited < 0 or recent < 0 or recent_window < 1:
        raise ValueError(f"expected visited, recent >= 0 and recent_window >= 1, got {visited}, {recent}, {recent_window}")
    record_states = visited + recent > 0
    if record_states:
        rng = np.random.default_rng(seed)
        history = np.zeros((env.config.max_steps + 1, num_envs, env.max_arms, 6))
        states = [None] * total

        def record():
            steps_now = np.minimum(np.asarray(env.core.episode_steps), history.shape[0] - 1)
            history[steps_now, np.arange(num_envs)] = env.core.joint_positions

        record()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit="episode", desc="episodes")
    while not recorded.all():
        t0 = time.perf_counter()
        actions = policy.act(env) if uses_env else policy.act(obs)
        dt = time.perf_counter() - t0
        if not uses_env:
            weight = np.where(fresh, 0, np.maximum(env.core.num_arms, 1)).astype(float)
            episode_time += dt * weight / max(weight.sum(), 1.0)
        obs, _, term, trunc, info = env.step(actions)
        if record_states:
            record()
        done = (term | trunc) & ~fresh
        # A finished env still reports its episode's task index; sequential order wraps around,
        # so tasks past `total` or already recorded are skipped.
        for e in np.flatnonzero(done):
            k = int(info["task_index"][e])
            if k < total and not recorded[k]:
                recorded[k] = True
                success[k] = info["success"][e]
                collided[k] = term[e] and not info["success"][e]
                truncated[k] = trunc[e]
                n = int(info["num_arms"][e])
                arm_success[k] = float(np.mean(info["reached"][e, :n] & ~info["collided"][e, :n])) if n else 0.0
                steps[k] = info["episode_steps"][e]
                compute_time[k] = policy.compute_time[e] if uses_env else episode_time[e]
                if record_states:
                    end = int(info["episode_steps"][e]) + (0 if collided[k] else 1)  # steps 0..end-1
                    first = max(0, end - recent_window)
                    pick = np.union1d(rng.choice(end, size=min(visited, end), replace=False),
                                      first + rng.choice(end - first, size=min(recent, end - first), replace=False))
                    states[k] = history[pick.astype(np.int64), e, :int(info["num_arms"][e])].copy()
                if bar is not None:
                    bar.update(1)
            episode_time[e] = 0.0
        fresh = term | trunc
    if bar is not None:
        bar.close()
    counts = tasks.arm_counts[:total].astype(int)
    by_arms = {int(n): float(success[counts == n].mean()) for n in np.unique(counts)}
    checks, exact, gjk = env.core.collision_queries
    out = {"success": success, "collided": collided, "truncated": truncated, "steps": steps, "num_arms": counts,
           "arm_success": arm_success,
           "compute_time": compute_time, "success_rate": float(success.mean()), "success_by_arms": by_arms,
           "collision_queries": {"checks": int(checks), "exact": int(exact), "gjk": int(gjk)}}
    if record_states:
        out["visited"] = states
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
