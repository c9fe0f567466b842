"""The held-out evaluation a training run repeats (every ``eval_every`` updates and at its end):
the current actor run as the config's planner on fixed tasks at the final tolerances."""

from __future__ import annotations

from . import _core

#: The seed of the held-out evaluation tasks (generate_tasks), apart from the training streams.
EVAL_SEED = 987_654_321


class HeldOut:
    """The held-out evaluation of a run with ``config`` (a :class:`armada.TrainConfig`):
    ``eval_tasks`` tasks of the run's team sizes and mode, drawn once from :data:`EVAL_SEED`, run
    by the config's planner spec (its safety filter's checkers built once)."""

    def __init__(self, config):
        self.config = config
        self.tasks = None
        self.safety = None

    def evaluate(self, policy: "_core.Policy") -> dict:
        """Success and collision rates of ``policy`` as the config's planner (eval_success,
        eval_collision, and eval_success_N for each team size N of 1-4 in the tasks)."""
        from .episodes import run_episodes
        from .tasks import generate_tasks
        c = self.config
        if self.tasks is None:
            self.tasks = generate_tasks(c.eval_tasks, arms=tuple(c.arms), mode=c.mode, seed=EVAL_SEED)
        # A mixture head's sampling is set by the spec: on a copy, so that the rollouts' and
        # DAgger's policy keeps its own.
        if policy.components > 1:
            policy = _core.Policy.from_arrays(policy.arrays())
        if self.safety is None:
            self.safety = c.planner.safety_filter()
        planner = c.planner.build(policy, seed=EVAL_SEED, safety_filter=self.safety)
        result = run_episodes(planner, self.tasks, config=c.eval_env_config(), num_envs=min(32, c.eval_tasks),
                              threads=c.env_threads)
        out = {"eval_success": float(result["success"].mean()), "eval_collision": float(result["collided"].mean())}
        for n, rate in result["success_by_arms"].items():
            if 1 <= n <= 4:  # by team size, for runs on a mix (columns eval_success_N)
                out[f"eval_success_{n}"] = rate
        return out
