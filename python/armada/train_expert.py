"""The expert's part of a training run: the BiRRT demonstrations a :class:`armada.train.Trainer`
stores (the warm start's prefill, its DAgger rounds, and those planned on failure by the rollout
workers), with their counters in the run's state."""

from __future__ import annotations

import numpy as np

from . import _core

# Keys of the TaskSamplerSource reserved for the warm-start demonstrations (the envs draw theirs
# from seeded 64-bit streams; these keys sit apart from the evaluation's generate_tasks seed).
PREFILL_KEY_BASE = 1 << 62
# Keys of the DAgger rounds' training tasks (after the prefill's, far from them).
DAGGER_KEY_BASE = (1 << 62) + (1 << 40)


class ExpertFeed:
    """Plans and executes the demonstrations of a run with ``config`` (a
    :class:`armada.TrainConfig`) on the training ``env`` (a :class:`armada.VecEnv`), counting
    them in ``state`` (the run's loop state: expert_tasks, expert_planned, expert_stored,
    dagger_rounds, prefilled)."""

    def __init__(self, config, env, state: dict):
        self.config = config
        self.env = env
        self.state = state
        self.expert_config = config.env_config()

    def _count(self, tasks: int, planned: int, stored: int) -> None:
        self.state["expert_tasks"] += int(tasks)
        self.state["expert_planned"] += int(planned)
        self.state["expert_stored"] += int(stored)

    def store(self, keys, buffer, tolerances=None, source=None) -> tuple[int, int]:
        """Plans tasks ``keys`` of ``source`` (default: the env's task source) and executes the
        solved ones into ``buffer`` at ``tolerances`` (position, orientation; default: the
        curriculum's in force, so an execution ends, and is rewarded, as the env's episode would).
        Returns (planned, stored)."""
        from .bc import store_demonstrations
        source = self.env.tasks if source is None else source
        cfg, c = self.expert_config, self.config
        if tolerances is None:
            tolerances = (self.env.core.position_tolerance, self.env.core.orientation_tolerance)
        cfg.position_tolerance, cfg.orientation_tolerance = float(tolerances[0]), float(tolerances[1])
        planned, stored = store_demonstrations(source, keys, buffer, cfg, c.env_threads, c.expert_shortcut,
                                               c.expert_clearance, c.expert_attempts)
        self._count(len(keys), planned, stored)
        return planned, stored

    def record_planned(self, planned: dict, buffer) -> None:
        """Executes a batch of demonstrations a rollout worker planned (see
        :meth:`armada.rollouts.RolloutWorker.collect`) into ``buffer`` at the tolerances it planned
        them at."""
        from .rollouts import planned_source
        keys = planned["keys"]
        source, record_keys = planned_source(self.env.tasks, keys, planned["starts"], self.config.mode == "dynamic")
        cfg = self.expert_config
        cfg.position_tolerance, cfg.orientation_tolerance = planned["tolerances"]
        stored = buffer.record_demonstrations(source, record_keys, planned["actions"], planned["action_counts"], cfg)
        self._count(len(keys), planned["planned"], stored)

    def judged_config(self) -> "_core.EnvConfig":
        """The env config of the warm start's rollouts and demonstrations: the training env's
        rewards (what the critics learn from) at the evaluation's tolerances, without the
        curriculum."""
        final, judged = self.config.env_config(), self.config.eval_env_config()
        final.position_tolerance, final.orientation_tolerance = judged.position_tolerance, judged.orientation_tolerance
        curriculum = final.curriculum
        curriculum.enabled = False
        final.curriculum = curriculum
        return final

    def dagger_round(self, policy, demos) -> dict:
        """One DAgger round of the warm start (see ``bc_dagger_rounds``): ``policy``'s failures on
        fresh training tasks, labelled by the expert from the states they visited, into ``demos``
        at the evaluation's tolerances. Returns :func:`armada.bc.label_visited_states`' counts."""
        from .bc import label_visited_states
        from .rollouts import task_set_of
        c, s = self.config, self.state
        keys = DAGGER_KEY_BASE + s["dagger_rounds"] * c.bc_dagger_tasks + np.arange(c.bc_dagger_tasks, dtype=np.uint64)
        tasks = task_set_of(self.env.tasks, keys, dynamic=c.mode == "dynamic")
        info = label_visited_states(policy, tasks, demos, c.bc_dagger_states, c.env_threads,
                                    config=self.judged_config(), seed=c.seed + s["dagger_rounds"],
                                    shortcut=c.expert_shortcut, clearance=c.expert_clearance,
                                    attempts=c.expert_attempts)
        self._count(info["states"], info["planned"], info["stored"])
        s["dagger_rounds"] += 1
        return info

    def prefill(self, demos, bar=None) -> None:
        """Plans the warm-start demonstrations into ``demos`` at the evaluation's tolerances:
        executions then run to the final precision, which behaviour cloning learns (at the
        curriculum's loose first levels they would stop 10 cm short). ``bar``: a progress bar
        updated per task."""
        c = self.config
        final = c.eval_env_config()
        tolerances = (final.position_tolerance, final.orientation_tolerance)
        for start in range(0, c.prefill_demonstrations, 500):
            n = min(500, c.prefill_demonstrations - start)
            self.store(PREFILL_KEY_BASE + np.arange(start, start + n, dtype=np.uint64), demos, tolerances)
            if bar is not None:
                bar.update(n)
        self.state["prefilled"] = True
