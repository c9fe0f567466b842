"""Running a planner on a task set, each task once, through :class:`armada.VecEnv`: the episode
runner under every evaluation, study and training loop (:func:`run_episodes`)."""

from __future__ import annotations

import time

import numpy as np

from .deadlocks import DeadlockWatch


class _VisitedStates:
    """The joint configurations of every env's episode so far (one row per step), and the
    sample of them :func:`run_episodes` returns with ``visited`` / ``recent``."""

    def __init__(self, env, visited: int, recent: int, window: int, seed: int):
        self.env, self.visited, self.recent, self.window = env, visited, recent, window
        self.rng = np.random.default_rng(seed)
        self.history = np.zeros((env.config.max_steps + 1, env.num_envs, env.max_arms, 6))
        self.record()

    def record(self) -> None:
        """Stores every env's configuration at its episode's current step."""
        steps = np.minimum(np.asarray(self.env.core.episode_steps), self.history.shape[0] - 1)
        self.history[steps, np.arange(self.env.num_envs)] = self.env.core.joint_positions

    def sample(self, e: int, steps: int, collided: bool, arms: int) -> np.ndarray:
        """Up to ``visited`` of env ``e``'s configurations before its episode's end (a colliding
        episode's last left out), drawn without replacement, and ``recent`` more from the last
        ``window`` of them: (k, arms, 6)."""
        end = steps + (0 if collided else 1)  # steps 0..end-1
        first = max(0, end - self.window)
        pick = np.union1d(self.rng.choice(end, size=min(self.visited, end), replace=False),
                          first + self.rng.choice(end - first, size=min(self.recent, end - first), replace=False))
        return self.history[pick.astype(np.int64), e, :arms].copy()


def _record(out: dict, k: int, e: int, term: bool, trunc: bool, info: dict, compute_time: float, watch) -> int:
    """Writes env ``e``'s finished episode into row ``k`` of ``out``; returns its arm count."""
    n = int(info["num_arms"][e])
    out["success"][k] = info["success"][e]
    out["collided"][k] = term and not info["success"][e]
    out["truncated"][k] = trunc
    out["arm_success"][k] = float(np.mean(info["reached"][e, :n] & ~info["collided"][e, :n])) if n else 0.0
    out["steps"][k] = info["episode_steps"][e]
    out["compute_time"][k] = compute_time
    out["deadlock_steps"][k], out["deadlock_at_end"][k], out["held_at_end"][k] = watch.end(e)
    return n


def run_episodes(policy, tasks, config=None, num_envs: int = 16, threads: int = 1, max_episodes: int | None = None,
                 progress: bool = False, visited: int = 0, seed: int = 0, recent: int = 0,
                 recent_window: int = 20) -> dict:
    """Runs ``policy`` on every task of a TaskSet once, in order, through :class:`armada.VecEnv`.
    ``policy.act(obs)`` maps observations to (E, A, 6) actions; a planner that needs the env's
    state instead (``uses_env = True``, as :class:`armada.ReplanningBiRRT`) gets ``act(env)`` and
    reports its own per-env ``compute_time``.

    Returns per-task arrays: success, collided (any arm), truncated, steps, num_arms,
    arm_success (the share of the task's arms at their targets and in no collision at the end;
    a collision ends the episode for every arm, as the env does) and compute_time (seconds: for
    an observation policy, the time of each batched ``act`` call shared among the envs in
    proportion to their arm counts, summed over the episode's steps), deadlock_steps,
    deadlock_at_end and held_at_end (:class:`armada.deadlocks.DeadlockWatch`), the summary
    success rate by arm count, and
    ``collision_queries``: the env's collision queries (``checks``), how many of them ran an exact
    polytope test (``exact``) and how many a GJK search (``gjk``).

    With ``visited`` > 0 it also returns ``visited``: per task, an array (k, num_arms, 6) of up
    to ``visited`` joint configurations the episode passed through, drawn without replacement
    (``seed``) from its steps before the end (a colliding episode's last state is left out), and
    ``recent`` more from its last ``recent_window`` of those steps (where it collided or stalled),
    for labelling the states a policy visits with the expert (DAgger)."""
    from .envs import VecEnv

    visited, recent = int(visited), int(recent)
    if visited < 0 or recent < 0 or recent_window < 1:
        raise ValueError(f"expected visited, recent >= 0 and recent_window >= 1, got {visited}, {recent}, {recent_window}")
    total = len(tasks) if max_episodes is None else min(len(tasks), int(max_episodes))
    num_envs = max(1, min(num_envs, total))
    env = VecEnv(num_envs=num_envs, tasks=tasks, config=config, threads=threads, task_order="sequential")
    obs, info = env.reset(seed=0)
    uses_env = bool(getattr(policy, "uses_env", False))
    out = {"success": np.zeros(total, bool), "collided": np.zeros(total, bool), "truncated": np.zeros(total, bool),
           "steps": np.zeros(total, np.int32), "arm_success": np.zeros(total), "compute_time": np.zeros(total),
           "deadlock_steps": np.zeros(total, np.int64), "deadlock_at_end": np.zeros(total, bool),
           "held_at_end": np.zeros(total, bool)}
    recorded = np.zeros(total, bool)
    episode_time = np.zeros(num_envs)
    fresh = np.zeros(num_envs, bool)  # reset on this step (its action is ignored)
    states = _VisitedStates(env, visited, recent, recent_window, seed) if visited + recent > 0 else None
    watch = DeadlockWatch(num_envs)
    found = [None] * total
    from tqdm import tqdm
    bar = tqdm(total=total, unit="episode", desc="episodes", disable=not progress)
    while not recorded.all():
        t0 = time.perf_counter()
        actions = policy.act(env) if uses_env else policy.act(obs)
        dt = time.perf_counter() - t0
        if not uses_env:
            weight = np.where(fresh, 0, np.maximum(env.core.num_arms, 1)).astype(float)
            episode_time += dt * weight / max(weight.sum(), 1.0)
        obs, _, term, trunc, info = env.step(actions)
        if states is not None:
            states.record()
        watch.update(obs, info, skip=fresh)
        # A finished env still reports its episode's task index; sequential order wraps around,
        # so tasks past `total` or already recorded are skipped.
        for e in np.flatnonzero((term | trunc) & ~fresh):
            k = int(info["task_index"][e])
            if k < total and not recorded[k]:
                recorded[k] = True
                n = _record(out, k, e, bool(term[e]), bool(trunc[e]), info,
                            policy.compute_time[e] if uses_env else episode_time[e], watch)
                if states is not None:
                    found[k] = states.sample(e, int(info["episode_steps"][e]), bool(out["collided"][k]), n)
                bar.update(1)
            else:
                watch.end(e)
            episode_time[e] = 0.0
        fresh = term | trunc
    bar.close()
    counts = tasks.arm_counts[:total].astype(int)
    checks, exact, gjk = env.core.collision_queries
    out.update(num_arms=counts, success_rate=float(out["success"].mean()),
               success_by_arms={int(n): float(out["success"][counts == n].mean()) for n in np.unique(counts)},
               collision_queries={"checks": int(checks), "exact": int(exact), "gjk": int(gjk)})
    if states is not None:
        out["visited"] = found
    return out
