"""Training rollouts: the part of a training round that steps the envs, here or on a Ray cluster.

A :class:`RolloutWorker` owns a :class:`armada.VecEnv` and an Eigen :class:`armada.Policy`. It
steps its envs with exploratory actions, queues the tasks its policy failed and plans their
expert demonstrations (BiRRT, the expensive part), and hands everything back as numpy arrays:
the transitions of every arm, the episodes' outcomes, and the planned demonstrations as action
rows. The learner (:class:`armada.train.Trainer`) owns the buffers: it adds the transitions to
its C++ replay buffer and executes the demonstrations' actions into its demonstration buffer.

The learner talks to its workers through one of two rollout groups with the same interface:

- :class:`LocalRollouts`: one worker in the learner's process, stepping the learner's own env (the
  single-machine path, ``armada train``);
- :class:`RayRollouts`: ``workers`` Ray actors (``armada train --ray [ADDRESS] --workers N``), each
  with its own env and policy. Each round's collection runs while the learner updates: the
  learner gathers the round it launched before, then launches the next with the newest weights
  (the policy acting is one round behind the learner's). A worker whose process dies is replaced
  by a new actor that continues from the state it last reported; the round it was collecting is
  lost, nothing else.

A worker's small state (its random stream and its queued failures) travels with every round's
result, so the learner's checkpoint holds it and a resumed run's workers continue from it.
"""

from __future__ import annotations

import time

import numpy as np

from . import _core
from .baselines import Homing
from .escape import Escape
from .envs import VecEnv

#: Times in a row one worker may be replaced before the run gives up on it.
MAX_REPLACEMENTS = 3

#: Seconds the rollout workers may take to start (a cluster with too few CPUs never starts them).
START_TIMEOUT = 120.0

# Worker k > 0's env stream is the learner's seed moved by k of these (a 64-bit odd constant).
_SEED_STRIDE = 0x9E3779B97F4A7C15


def worker_env_seed(base: int, index: int) -> int:
    """The env seed of worker ``index`` of a run whose round-0 seed is ``base``."""
    return (int(base) + index * _SEED_STRIDE) % (2**63)


def task_set_of(source, keys, starts=None, dynamic: bool = False):
    """Tasks ``keys`` of a C++ task source as a :class:`armada.TaskSet`, optionally with other
    start rows (one (n, 6) block per task, as a flat list or array)."""
    from .tasks import TaskSet
    tasks = source.tasks(np.asarray(keys, dtype=np.uint64))
    if starts is not None:
        tasks["start"] = np.concatenate([np.asarray(q, dtype=np.float64).reshape(-1, 6) for q in starts])
    return TaskSet(tasks["arm_counts"], tasks["speed"], tasks["difficulty"], tasks["base_poses"], tasks["start"],
                   tasks["goal"], tasks["goal_end"], tasks["target_poses"], dynamic=dynamic)


def planned_source(tasks, keys, starts=None, dynamic: bool = False):
    """The task source and keys a batch of failed tasks is planned and executed on: ``keys`` of
    ``tasks`` themselves, or (``starts`` given) those tasks from the visited starts as a list of
    their own, keyed 0..n-1. The worker that plans a batch and the learner that executes it both
    use this, so they see the same tasks."""
    keys = np.asarray(keys, dtype=np.uint64)
    if starts is None:
        return tasks, keys
    return task_set_of(tasks, keys, starts, dynamic).to_source(), np.arange(len(keys), dtype=np.uint64)


class RolloutWorker:
    """Steps a VecEnv of the training config with the actor's exploratory actions.

    ``config``: a :class:`armada.TrainConfig` or its dict; ``index``: the worker's number
    (worker 0 draws its noise from the run's seed, as the single-machine loop always has);
    ``env_seed``: the seed of its env's task streams; ``state``: a :meth:`state` it continues
    from; ``env``: an existing VecEnv to step (the learner's own, on the local path)."""

    def __init__(self, config, index: int = 0, env_seed: int = 0, state: dict | None = None, env=None):
        from .train_config import TrainConfig
        c = config if isinstance(config, TrainConfig) else TrainConfig.from_dict(dict(config))
        self.config = c
        self.index = int(index)
        self.env = env if env is not None else VecEnv(num_envs=c.num_envs, config=c.env_config(), arms=tuple(c.arms),
                                                      mode=c.mode, max_arms=int(c.arms[1]), threads=c.env_threads)
        self.expert_config = c.env_config()
        self.rng = np.random.default_rng(c.seed if self.index == 0 else [c.seed, self.index])
        self.pending_failures: list = []
        self.pending_visited: list = []
        if state:
            if state.get("rng") is not None:
                self.rng.bit_generator.state = state["rng"]
            self.pending_failures = list(state.get("pending_failures", []))
            self.pending_visited = list(state.get("pending_visited", []))
            if state.get("level") is not None and self.env.curriculum_level is not None:
                self.env.core.set_curriculum_level(int(state["level"]))
        self.policy = None
        # The planner's homing and filter are part of the env (TrainConfig.planner).
        self.homing = Homing(None, c.planner.homing) if c.planner.homing > 0 else None
        self.escape = (Escape(None, c.planner.escape, c.planner.escape_progress, c.planner.escape_steps,
                              c.planner.escape_step, retreat=c.planner.escape_retreat)
                       if c.planner.escape > 0 else None)
        self.safety = c.planner.safety_filter()  # None without one
        self._timings: dict = {}
        self._obs, _ = self.env.reset(seed=int(env_seed))
        self._fresh = np.zeros(c.num_envs, bool)
        self._history = np.zeros((self.expert_config.max_steps + 1, c.num_envs, self.env.max_arms, 6))
        self._record_history()

    # -- what the learner asks for ----------------------------------------------------------------
    def state(self) -> dict:
        """The small state a replacement or a resumed run continues from (plain data)."""
        return {"rng": self.rng.bit_generator.state, "pending_failures": list(self.pending_failures),
                "pending_visited": list(self.pending_visited), "level": self.env.curriculum_level}

    def node(self) -> str:
        """The Ray node this worker runs on ("local" outside Ray)."""
        try:
            import ray
            if ray.is_initialized():
                return ray.get_runtime_context().get_node_id()
        except ImportError:  # pragma: no cover - Ray is optional
            pass
        return "local"

    def pid(self) -> int:
        """The worker's process id."""
        import os
        return os.getpid()

    def collect(self, steps: int, policy=None, level: int | None = None) -> dict:
        """Runs ``steps`` vector env steps and returns the round as plain arrays (see the module
        docstring): the N arm transitions of the round in env-step, env, arm order, ``obs`` /
        ``next_obs`` (N, S, 107) with ``length`` / ``next_length`` (N,), ``actions`` (N, 6),
        ``rewards`` and ``terminal`` (N,), for ``ReplayBuffer.add_batch``; ``env_steps``; ``outcomes`` (1 success,
        0 time-out, -1 collision per finished episode); ``demonstrations`` (planned batches);
        ``level`` (the curriculum level in force); ``state``; ``profile`` (seconds by part).
        ``policy`` is an :class:`armada.Policy` or its arrays (``Sac.actor_arrays()``) to act
        with from now on; ``level`` raises the curriculum to the team's level."""
        if policy is not None:
            self.policy = policy if isinstance(policy, _core.Policy) else _core.Policy.from_arrays(policy)
        if self.policy is None:
            raise ValueError("expected a policy for the worker's first collect()")
        if int(steps) < 1:
            raise ValueError(f"expected steps >= 1, got {steps}")
        if level is not None and self.env.curriculum_level is not None and int(level) > self.env.curriculum_level:
            self.env.core.set_curriculum_level(int(level))
        self._timings = {}
        parts = {k: [] for k in ("obs", "length", "actions", "rewards", "next_obs", "next_length", "terminal")}
        out = {"env_steps": 0, "outcomes": [], "demonstrations": []}
        for _ in range(int(steps)):
            self._step(parts, out)
        # Only the arm slots that hold a transition travel (a 1-4 arm mix leaves about a third of
        # the (env, arm) slots empty); their order is the buffer's insertion order.
        flat = {k: np.concatenate(v) for k, v in parts.items()}
        E, A = flat["length"].shape
        keep = np.flatnonzero(((flat["length"] > 0) & (flat["next_length"] > 0)).reshape(-1))
        for k, v in flat.items():
            out[k] = v.reshape((E * A,) + v.shape[2:])[keep]
        out.update(level=self.env.curriculum_level, state=self.state(), profile=self._timings, index=self.index)
        return out

    # -- the steps ---------------------------------------------------------------------------------
    def _time(self, part: str, t: float) -> None:
        self._timings[part] = self._timings.get(part, 0.0) + time.perf_counter() - t

    def _act(self, obs: dict) -> np.ndarray:
        c = self.config
        out = self.policy.forward(obs).astype(np.float64)
        K = int(getattr(c, "components", 1))
        if K > 1:
            # A mixture head: each arm draws its component by the mixture weights, then samples it.
            logits = _core.MIXTURE_LOGIT_SCALE * out[..., 12 * K:]
            weight = np.exp(logits - logits.max(-1, keepdims=True))
            cumulative = np.cumsum(weight / weight.sum(-1, keepdims=True), -1)
            pick = np.minimum((cumulative < self.rng.random(cumulative.shape[:-1] + (1,))).sum(-1), K - 1)
            take = pick[..., None, None].repeat(6, -1)
            mean = np.take_along_axis(out[..., :6 * K].reshape(out.shape[:-1] + (K, 6)), take, -2)[..., 0, :]
            spread = np.take_along_axis(out[..., 6 * K:12 * K].reshape(out.shape[:-1] + (K, 6)), take, -2)[..., 0, :]
        else:
            mean, spread = out[..., :6], out[..., 6:12]
        var = c.min_variance + (c.max_variance - c.min_variance) * 0.5 * (spread + 1.0)
        return mean + np.sqrt(var) * self.rng.standard_normal(mean.shape)

    def _step(self, parts: dict, out: dict) -> None:
        """One vector env step: its transitions into ``parts``, failures queued and planned."""
        c, env, obs = self.config, self.env, self._obs
        t = time.perf_counter()
        actions = self._act(obs)
        self._time("act", t)
        t = time.perf_counter()
        applied = actions  # the homing and the filter are part of the env: the buffer keeps the actions before them
        if self.homing is not None:
            applied = self.homing.apply(obs, applied)
        if self.escape is not None:
            applied = self.escape.apply(obs, applied)
        if self.safety is not None:
            applied, _ = self.safety.filter(obs, applied)
        if self.homing is not None or self.escape is not None or self.safety is not None:
            self._time("safety", t)
            t = time.perf_counter()
        next_obs, _, term, trunc, info = env.step(applied)
        self._time("env", t)
        # NEXT_STEP autoreset: an env that finished last step has just been reset, so its
        # "transition" joins two episodes and is not stored (length 0 slots are skipped).
        parts["obs"].append(obs["sequence"])
        parts["length"].append(np.where(self._fresh[:, None], 0, obs["length"]).astype(np.int32))
        parts["actions"].append(actions)
        parts["rewards"].append(np.asarray(info["arm_rewards"], dtype=np.float64))
        parts["next_obs"].append(next_obs["sequence"])
        parts["next_length"].append(np.asarray(next_obs["length"], dtype=np.int32))
        parts["terminal"].append(np.repeat(term[:, None], env.max_arms, axis=1).astype(np.uint8))
        out["env_steps"] += int((~self._fresh).sum())
        done = (term | trunc) & ~self._fresh
        for e in np.flatnonzero(done):
            success = bool(info["success"][e])
            out["outcomes"].append(1 if success else (-1 if term[e] else 0))
            if not success and c.expert_on_failure:
                key = int(info["task_index"][e])
                if c.expert_from in ("start", "both"):
                    self.pending_failures.append(key)
                if c.expert_from in ("visited", "both") and c.mode == "static":
                    end = int(info["episode_steps"][e])
                    step = int(self.rng.integers(max(0, end - c.expert_rewind), end)) if end > 0 else 0
                    n = int(info["num_arms"][e])
                    self.pending_visited.append([key, self._history[step, e, :n].reshape(-1).tolist()])
        self._fresh = term | trunc
        self._obs = next_obs
        self._record_history()
        if len(self.pending_failures) >= c.expert_batch:
            out["demonstrations"].append(self._plan(self.pending_failures, None))
            self.pending_failures = []
        if len(self.pending_visited) >= c.expert_batch:
            out["demonstrations"].append(self._plan([k for k, _ in self.pending_visited],
                                                    [q for _, q in self.pending_visited]))
            self.pending_visited = []

    def _record_history(self) -> None:
        """Keeps every env's joint positions by episode step (the "visited" demonstration starts)."""
        core = self.env.core
        steps = np.minimum(np.asarray(core.episode_steps), self._history.shape[0] - 1)
        self._history[steps, np.arange(core.num_envs)] = core.joint_positions

    def _plan(self, keys: list, starts: list | None) -> dict:
        """Plans failed tasks (from their starts, or from ``starts``) at the tolerances in force."""
        from .bc import plan_demonstrations
        t = time.perf_counter()
        c = self.config
        tolerances = (float(self.env.core.position_tolerance), float(self.env.core.orientation_tolerance))
        keys = np.asarray(keys, dtype=np.uint64)
        source, plan_keys = planned_source(self.env.tasks, keys, starts, c.mode == "dynamic")
        cfg = self.expert_config
        cfg.position_tolerance, cfg.orientation_tolerance = tolerances
        raw = plan_demonstrations(source, plan_keys, cfg, c.env_threads, c.expert_shortcut, c.expert_clearance,
                                  c.expert_attempts)
        self._time("expert", t)
        return {"keys": keys, "starts": None if starts is None else [list(q) for q in starts],
                "actions": raw["actions"], "action_counts": raw["action_counts"],
                "planned": int(raw["success"].sum()), "tolerances": tolerances}


def rollout_group(config, env_seed: int, states, env, ray_address: str | None = None, workers: int = 1, log=print):
    """The rollout group of a run with ``config``: one :class:`RolloutWorker` on the learner's
    ``env`` (:class:`LocalRollouts`), or, with ``ray_address``, ``workers`` Ray actors
    (:class:`RayRollouts`, their placement reported through ``log``); ``states``: the workers'
    states a resumed run continues from (None: fresh)."""
    states = list(states or [])
    if ray_address is None:
        return LocalRollouts(RolloutWorker(config, 0, env_seed, states[0] if states else None, env=env), states)
    group = RayRollouts(config, workers, ray_address, env_seed, states, num_cpus=config.env_threads, log=log)
    log(f"{workers} rollout worker(s) on Ray, on {len(set(group.nodes))} node(s)")
    return group


class LocalRollouts:
    """The single-machine rollout group: one :class:`RolloutWorker` in the learner's process."""

    remote = False

    def __init__(self, worker: RolloutWorker, states: list = ()):
        self.worker = worker
        self.restarts = 0
        self.nodes = ["local"]
        self._others = list(states)[1:]  # the states of a Ray run's other workers, kept for its resume

    @property
    def states(self) -> list:
        """Every worker's state: this one's, then those of a Ray run's other workers."""
        return [self.worker.state()] + self._others

    def collect(self, steps: int, policy: "_core.Policy", arrays_fn=None, level: int | None = None) -> list:
        """This round's result (a list of one), collected now with ``policy``."""
        return [self.worker.collect(steps, policy=policy, level=level)]

    def close(self) -> None:
        pass


class RayRollouts:
    """``workers`` :class:`RolloutWorker` Ray actors of ``num_cpus`` CPUs each (see the module
    docstring). ``states[k]`` is worker k's state to continue from (None: a fresh one);
    ``env_seed`` the round-0 env seed (worker k's is :func:`worker_env_seed`)."""

    remote = True

    def __init__(self, config, workers: int, ray_address: str | None, env_seed: int, states: list,
                 num_cpus: float = 1, log=None):
        from . import distributed
        if int(workers) < 1:
            raise ValueError(f"expected workers >= 1, got {workers}")
        self.ray = distributed.init(ray_address)
        self.config = config.to_dict()
        self.env_seed = int(env_seed)
        # A run resumed with fewer workers keeps the others' states for a later resume with more.
        self.states = list(states) + [None] * max(0, int(workers) - len(states))
        self._actor = self.ray.remote(num_cpus=num_cpus, max_restarts=0)(RolloutWorker)
        self.restarts = 0
        self.actors = [self._start(k) for k in range(int(workers))]
        self._failures = [0] * int(workers)
        self.inflight: dict = {}
        self._log = log
        try:
            self.nodes = self.ray.get([a.node.remote() for a in self.actors], timeout=START_TIMEOUT)
        except self.ray.exceptions.GetTimeoutError as e:
            cpus = self.ray.cluster_resources().get("CPU", 0)
            self.close()
            raise RuntimeError(f"{workers} rollout workers of {num_cpus} CPU(s) each did not start within "
                               f"{START_TIMEOUT:.0f} s; the cluster has {cpus:g} CPU(s)") from e

    def _start(self, k: int):
        # A replacement starts a fresh env stream (its old one cannot be recovered): the seed moves
        # on with every launch so it does not replay the episodes the lost worker already ran.
        seed = (worker_env_seed(self.env_seed, k) + self.restarts) % (2**63)
        return self._actor.remote(self.config, k, seed, self.states[k])

    def pids(self) -> list:
        """The workers' process ids."""
        return self.ray.get([a.pid.remote() for a in self.actors])

    def _launch(self, k: int, steps: int, weights, level) -> None:
        self.inflight[k] = self.actors[k].collect.remote(steps, weights, level)

    def collect(self, steps: int, policy=None, arrays_fn=None, level: int | None = None) -> list:
        """The results of the round launched last time (launching it first on the first call),
        then the next round is launched with the newest weights (``arrays_fn()``) while the
        learner updates. A worker that died is replaced and its round is left out."""
        ray = self.ray
        weights = ray.put(arrays_fn())
        if not self.inflight:
            for k in range(len(self.actors)):
                self._launch(k, steps, weights, level)
        results = []
        for k in sorted(self.inflight):
            try:
                r = ray.get(self.inflight[k])
            except ray.exceptions.RayActorError as e:
                self._failures[k] += 1
                if self._failures[k] > MAX_REPLACEMENTS:
                    raise RuntimeError(f"rollout worker {k} died {self._failures[k]} times in a row") from e
                self.restarts += 1
                if self._log is not None:
                    self._log(f"rollout worker {k} died ({type(e).__name__}); replacing it "
                              f"(replacement {self.restarts})")
                self.actors[k] = self._start(k)
                continue
            self._failures[k] = 0
            self.states[k] = r["state"]
            results.append(r)
        self.inflight = {}
        if results:
            level = max([level if level is not None else -1] + [r["level"] for r in results
                                                                  if r["level"] is not None])
            level = None if level < 0 else level
        for k in range(len(self.actors)):
            self._launch(k, steps, weights, level)
        return results

    def close(self) -> None:
        """Stops the workers (a round still in flight is dropped)."""
        for a in self.actors:
            try:
                self.ray.kill(a)
            except Exception:  # noqa: BLE001 - a dead actor needs no stopping
                pass
        self.actors, self.inflight = [], {}
