"""Training the decentralized policy: SAC with expert demonstrations on failed tasks (paper
§4.2-4.4), configured by YAML presets (configs/train/), resumable after any interruption.

The loop is thin Python over C++ kernels: :class:`armada.VecEnv` steps the envs, the Eigen
:class:`armada.Policy` (synchronised with the learner after every update round) picks the
exploratory actions, :class:`armada._core.ReplayBuffer` keeps the transitions, and
``armada._learn.Sac`` runs the updates in libtorch. One round:

1. ``env_steps_per_round`` vector steps with actions ``mean + sqrt(var) * noise``; every arm's
   transition goes to the replay buffer (team reward, per-arm flags, curriculum tolerances).
2. Every failed episode's task (collision or time-out) is queued; when ``expert_batch`` are
   queued, BiRRT plans them from their start and the demonstrations are executed through the env
   and stored (``expert_on_failure``): in the replay buffer (paper) or in a demonstration buffer
   that supplies ``demo_fraction`` of every batch (RLPD, Ball et al. 2023).
3. ``updates_per_round`` SAC updates once the buffer holds ``warmup`` transitions.

Steps 1 and 2 are the rollouts (:mod:`armada.rollouts`): a rollout worker steps the envs and plans
the failed tasks, the learner stores what it returns. On one machine the worker runs in the
learner's process on the learner's env; with ``ray_address`` (``armada train --ray [ADDRESS]
--workers N``) N workers run as Ray actors, collecting the next round while the learner updates.

An optional warm start plans ``prefill_demonstrations`` tasks into the demonstration buffer,
fits the actor to them for ``bc_updates`` steps (behaviour cloning) and lets the critics catch up
for ``critic_warmup_updates`` steps before the actor follows them.

The options are a :class:`armada.train_config.TrainConfig`. A run directory
(:mod:`armada.checkpoints`) holds ``config.yaml`` (the resolved options), ``log.csv``
(:mod:`armada.train_log`: one row per ``log_every`` updates; TensorBoard events as well when
``tensorboardX`` is installed),
``policy.armadapl`` (the latest actor, for :meth:`armada.Policy.load`), ``best.armadapl`` (the
best evaluated one), ``bc.armadapl`` (the actor at the end of the warm start) and
``profile.json`` (where the wall time went, see :data:`PROFILE_PARTS`) and
``checkpoints/`` (learner, buffers and loop state every ``checkpoint_every`` updates, written to
a fresh directory that a ``latest`` file then points to, so a kill -9 loses at most one
interval).

A run survives the machine too: :func:`export_state` copies its small state (a few MB, to
commit), and resuming from it rebuilds the buffers.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from . import _core
from .batches import RunBuffers
from .checkpoints import RESUMABLE_CHANGES, Checkpoints, export_state, open_run  # noqa: F401
from .envs import VecEnv
from .rollouts import rollout_group
from .train_config import TrainConfig
from .train_expert import ExpertFeed
from .train_eval import HeldOut
from .train_log import PROFILE_PARTS, Profile, RunLog, load_log, plot_learning_curves  # noqa: F401

def _fresh_state() -> dict:
    """The loop state of a new run (counters, streams, queues; checkpointed as state.json)."""
    return {"updates": 0, "bc_steps": 0, "dagger_rounds": 0, "critic_warmup_done": 0, "prefilled": False,
            "env_steps": 0, "transitions": 0, "episodes": 0, "wall_time": 0.0, "curriculum_level": 0, "rounds": 0,
            "expert_planned": 0, "expert_stored": 0, "expert_tasks": 0, "best_eval": -1.0,
            "log_rows": 0, "outcomes": [], "pending_failures": [], "pending_visited": [], "resumes": 0,
            "rng": None, "profile": {k: 0.0 for k in PROFILE_PARTS},
            "replay_rng": None, "demo_rng": None, "last": {}, "workers": [], "worker_restarts": 0,
            "worker_profile": {}}


def _learn_module():
    """armada._learn, or ImportError saying how to build it."""
    try:
        from . import _learn
    except ImportError as e:
        raise ImportError("training needs armada._learn (build with libtorch-dev installed)") from e
    return _learn


def _adopt_single_worker(state: dict) -> None:
    """Moves the stream and queues of a checkpoint of the loop before rollout workers into its
    worker 0's state."""
    if not state["workers"] and (state["rng"] is not None or state["pending_failures"] or state["pending_visited"]):
        state["workers"] = [{"rng": state["rng"], "pending_failures": state["pending_failures"],
                             "pending_visited": state["pending_visited"], "level": None}]
        state["pending_failures"], state["pending_visited"] = [], []


def _progress_bar(progress: bool, total, desc, unit):
    """A tqdm bar, or None without progress output."""
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit)


def _say(text: str) -> None:
    """A line beside the progress bars."""
    from tqdm import tqdm
    tqdm.write(text)


def _rates(outcomes) -> tuple:
    """Success and collision rates over the last 100 training episodes ("" before any)."""
    if not outcomes:
        return "", ""
    outcomes = np.array(outcomes)
    return float((outcomes == 1).mean()), float((outcomes == -1).mean())


def _counters(state: dict) -> dict:
    """The loop state a run returns: its counters, without the streams, queues and outcomes."""
    return {k: v for k, v in state.items() if k not in ("outcomes", "rng", "replay_rng", "demo_rng",
                                                       "pending_failures", "pending_visited", "last", "workers")}


class Trainer:
    """One training run in a directory (see the module docstring). ``Trainer(config, out)`` starts a
    run (``out`` must not hold one); ``Trainer(None, out, resume=True)`` continues the run in
    ``out`` from its latest checkpoint with its saved config (a config given with resume may
    differ from it only in :data:`armada.checkpoints.RESUMABLE_CHANGES`). :meth:`run` trains until
    the budget is spent and returns the summary. ``expert`` (an
    :class:`armada.train_expert.ExpertFeed`) plans its demonstrations."""

    def __init__(self, config: TrainConfig | None, out, resume: bool = False, progress: bool = True,
                 ray_address: str | None = None, workers: int = 1):
        if int(workers) < 1:
            raise ValueError(f"expected workers >= 1, got {workers}")
        if int(workers) > 1 and ray_address is None:
            raise ValueError("more than one rollout worker needs Ray (ray_address, --ray)")
        self.ray_address = ray_address
        self.workers = int(workers)
        _learn = _learn_module()
        self.run_dir = Path(out)
        self.progress = progress
        config = open_run(config, self.run_dir, resume)
        config.validate()
        self.config = c = config
        _learn.set_num_threads(int(c.torch_threads))
        self.sac = _learn.Sac(c.sac_options())
        self.buffers = RunBuffers(c)
        self.replay, self.demos = self.buffers.replay, self.buffers.demos
        self.env = VecEnv(num_envs=c.num_envs, config=c.env_config(), arms=tuple(c.arms), mode=c.mode,
                          max_arms=int(c.arms[1]), threads=c.env_threads)
        self.state = _fresh_state()
        self.timer = Profile(self.state)
        self.held_out = HeldOut(c)
        self.expert = ExpertFeed(c, self.env, self.state)
        self.checkpoints = Checkpoints(self.run_dir / "checkpoints", c.keep_checkpoints)
        if resume:
            self._load_checkpoint()
        _adopt_single_worker(self.state)
        self._say = _say if progress else (lambda text: None)
        self.rollouts = None
        self.outcomes = deque(self.state["outcomes"], maxlen=100)  # 1 success, 0 time-out, -1 collision
        self.log = RunLog(self.run_dir, self.state["log_rows"] if resume else None)
        self._arrays = self.sac.actor_arrays()
        self.policy = _core.Policy.from_arrays(self._arrays)

    def profile(self) -> dict:
        """The wall time by part (:data:`armada.train_log.PROFILE_PARTS`, seconds and share) and the
        Python loop's rest."""
        return self.timer.summary(float(self.state["wall_time"]))

    # -- checkpoints ----------------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        """Writes the learner, buffers and loop state to a new checkpoint (see
        :class:`armada.checkpoints.Checkpoints`)."""
        s = self.state
        s["outcomes"] = list(self.outcomes)
        if self.rollouts is not None:
            s["workers"] = list(self.rollouts.states)
        s.update(self.buffers.streams())
        s["curriculum_level"] = self.env.curriculum_level or 0
        s["log_rows"] = self.log.rows

        def write(directory: Path) -> None:
            self.sac.save(str(directory / "sac.pt"))
            self.buffers.save(directory, self.config.checkpoint_demonstrations)
            (directory / "state.json").write_text(json.dumps(s))

        return self.checkpoints.save(f"ckpt-{s['updates']:09d}-{s['bc_steps']:07d}-{s['rounds']:09d}", write)

    def _load_checkpoint(self) -> None:
        ckpt = self.checkpoints.latest()
        if ckpt is None:
            return  # interrupted before the first checkpoint: start over in the same directory
        self.state.update(json.loads((ckpt / "state.json").read_text()))
        self.sac.load(str(ckpt / "sac.pt"))
        self.buffers.restore(ckpt, self.state)
        if self.env.curriculum_level is not None:
            self.env.core.set_curriculum_level(int(self.state["curriculum_level"]))
        self.state["resumes"] += 1

    # -- the loop ---------------------------------------------------------------------------------
    def collect_round(self) -> None:
        """One round's rollouts (env_steps_per_round vector steps of every worker): transitions into
        the replay buffer, the demonstrations the workers planned into the demonstration buffer."""
        c, s = self.config, self.state
        level = self.env.curriculum_level
        if self.rollouts.remote:
            with self.timer.timed("rollouts"):
                results = self.rollouts.collect(c.env_steps_per_round, arrays_fn=lambda: self._arrays, level=level)
            s["worker_restarts"] = self.rollouts.restarts
        else:
            results = self.rollouts.collect(c.env_steps_per_round, self.policy, level=level)
        buffer = self.replay if c.expert_into == "replay" or self.demos is None else self.demos
        for r in results:
            profile = s["profile"] if not self.rollouts.remote else s.setdefault("worker_profile", {})
            for part, seconds in r["profile"].items():
                profile[part] = profile.get(part, 0.0) + seconds
            with self.timer.timed("buffer"):
                added = self.replay.add_batch({"sequence": r["obs"], "length": r["length"]}, r["actions"],
                                              r["rewards"], {"sequence": r["next_obs"], "length": r["next_length"]},
                                              r["terminal"])
            s["transitions"] += int(added)
            s["env_steps"] += int(r["env_steps"])
            s["episodes"] += len(r["outcomes"])
            self.outcomes.extend(r["outcomes"])
            for planned in r["demonstrations"]:
                with self.timer.timed("expert"):
                    self.expert.record_planned(planned, buffer)
            if self.rollouts.remote and r["level"] is not None and r["level"] > (self.env.curriculum_level or 0):
                self.env.core.set_curriculum_level(int(r["level"]))  # the team's level: the highest reached

    def evaluate(self) -> dict:
        """Success and collision rates of the current actor's mean on the held-out tasks at the
        final tolerances."""
        with self.timer.timed("eval"):
            return self.held_out.evaluate(self.policy)

    def _row(self, phase: str, stats: dict, t0: float) -> dict:
        s = self.state
        success, collision = _rates(self.outcomes)
        return {"phase": phase, "updates": s["updates"], "env_steps": s["env_steps"], "transitions": s["transitions"],
                "episodes": s["episodes"], "wall_time": round(s["wall_time"] + time.perf_counter() - t0, 2),
                "train_success": success, "train_collision": collision,
                "curriculum_level": self.env.curriculum_level if self.env.curriculum_level is not None else "",
                "position_tolerance": float(self.env.core.position_tolerance), "replay": len(self.replay),
                "demonstrations": len(self.demos) if self.demos is not None else 0,
                "expert_planned": s["expert_planned"], "expert_stored": s["expert_stored"], **stats}

    def _sync_policy(self) -> None:
        with self.timer.timed("sync"):
            self._arrays = self.sac.actor_arrays()
            self.policy = _core.Policy.from_arrays(self._arrays)

    def _out_of_time(self, t0: float) -> bool:
        """True past time_limit or total_env_steps, or once a stop was asked for (SIGINT / SIGTERM,
        see run)."""
        c, s = self.config, self.state
        return (self._stop.requested or (bool(c.total_env_steps) and s["env_steps"] >= c.total_env_steps)
                or (bool(c.time_limit) and s["wall_time"] + time.perf_counter() - t0 >= c.time_limit))

    def _stopped_summary(self, t0: float) -> dict:
        """Checkpoints a run stopped on a signal and returns its state, ``stopped`` set."""
        self._checkpoint(t0)
        self.log.close()
        return {**_counters(self.state), "stopped": True, "profile": self.profile(), "worker_nodes": []}

    def _checkpoint(self, t0: float) -> float:
        """Checkpoints with the wall time up to now; returns the new interval start."""
        now = time.perf_counter()
        self.state["wall_time"] += now - t0
        with self.timer.timed("checkpoint"):
            self.save_checkpoint()
        return now

    def run(self) -> dict:
        """Trains until total_updates (or time_limit) and returns the final state with the last
        evaluation; writes policy.armadapl (and best.armadapl).

        A SIGINT or SIGTERM (in the main thread) asks the run to stop: it finishes the call in
        progress (an update, a round of rollouts, an evaluation), writes policy.armadapl and a
        checkpoint, and returns with ``stopped`` True, so that ``resume`` continues where it
        stopped with nothing lost. A second SIGINT interrupts at once (KeyboardInterrupt), back
        to the last checkpoint."""
        with _StopOnSignal() as stop:
            self._stop = stop
            return self._run()

    def _run(self) -> dict:
        c, s = self.config, self.state
        t0 = time.perf_counter()
        if self.demos is not None and c.prefill_demonstrations and not s["prefilled"]:
            bar = _progress_bar(self.progress, c.prefill_demonstrations, "demonstrations", "task")
            with self.timer.timed("expert"):
                self.expert.prefill(self.demos, bar)
            if bar is not None:
                bar.close()
            t0 = self._checkpoint(t0)
        stopped, t0 = self._warm_start(t0)
        if stopped:
            return self._stopped_summary(t0)
        # SAC.
        self.sac.set_actor_learning_rate(c.actor_lr)
        env_seed = (c.seed * 1_000_003 + s["resumes"]) % (2**63)
        self._sync_policy()
        self.rollouts = rollout_group(self.config, env_seed, self.state.get("workers"), self.env,
                                      self.ray_address, self.workers, self._say)
        try:
            return self._sac(t0)
        finally:
            self.rollouts.close()

    def _warm_start(self, t0: float):
        """Behaviour cloning on the demonstration buffer, with DAgger rounds (bc_updates,
        bc_dagger_rounds). Returns (whether a stop was asked for before its end, the new interval
        start)."""
        c, s = self.config, self.state
        warm = c.bc_updates + c.bc_dagger_rounds * c.bc_dagger_updates
        if s["bc_steps"] < warm:
            self.sac.set_actor_learning_rate(c.bc_lr or c.actor_lr)
            bar = _progress_bar(self.progress, warm, "bc warm start", "step")
            if bar is not None:
                bar.update(s["bc_steps"])
            loss = float("nan")
            while s["bc_steps"] < warm and not self._out_of_time(t0):
                if s["dagger_rounds"] < c.bc_dagger_rounds and \
                        s["bc_steps"] >= c.bc_updates + s["dagger_rounds"] * c.bc_dagger_updates:
                    with self.timer.timed("dagger"):
                        self._sync_policy()
                        info = self.expert.dagger_round(self.policy, self.demos)
                    if bar is not None:
                        bar.write(f"dagger round {s['dagger_rounds']}: rollout success {info['success']:.3f}, "
                                  f"{info['stored']} of {info['states']} visited states labelled")
                    self.log.write(self._row("dagger", {"bc_loss": loss, "train_success": info["success"]}, t0))
                    t0 = self._checkpoint(t0)
                    continue
                with self.timer.timed("sampling"):
                    batch = self.demos.sample(c.batch)
                with self.timer.timed("updates"):
                    loss = self.sac.bc_update(batch)
                s["bc_steps"] += 1
                if bar is not None:
                    bar.update(1)
                if s["bc_steps"] % c.log_every == 0:
                    self.log.write(self._row("bc", {"bc_loss": loss}, t0))
                if s["bc_steps"] % c.checkpoint_every == 0 and s["bc_steps"] < warm:
                    t0 = self._checkpoint(t0)
            if bar is not None:
                bar.close()
            self._sync_policy()
            if self._stop.requested and s["bc_steps"] < warm:
                return True, t0
            if s["bc_steps"] == warm:
                self.policy.save(str(self.run_dir / "bc.armadapl"))  # the "No RL (BC)" policy of this run
                if c.eval_tasks:  # the warm start's own result: where the SAC curve starts from
                    self.log.write(self._row("bc", {"bc_loss": loss, **self.evaluate()}, t0))
                t0 = self._checkpoint(t0)
        return False, t0

    def _sac(self, t0: float) -> dict:
        c, s = self.config, self.state
        bar = _progress_bar(self.progress, c.total_updates, "sac", "update")
        if bar is not None:
            bar.update(s["updates"])
        last_eval = None
        stats = s.get("last", {})
        while s["updates"] < c.total_updates and not self._out_of_time(t0):
            self.collect_round()
            s["rounds"] += 1
            if len(self.replay) < c.warmup:
                continue
            for _ in range(c.updates_per_round):
                critic_only = s["critic_warmup_done"] < c.critic_warmup_updates
                with self.timer.timed("sampling"):
                    batch = self.buffers.batch(c.batch, c.demo_fraction)
                with self.timer.timed("updates"):
                    stats = self.sac.update(batch, update_actor=not critic_only)
                if critic_only:
                    s["critic_warmup_done"] += 1
                    if s["critic_warmup_done"] % c.checkpoint_every == 0:
                        t0 = self._checkpoint(t0)
                    continue
                s["updates"] += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(success=_rates(self.outcomes)[0], level=self.env.curriculum_level)
                row = None
                if c.eval_every and s["updates"] % c.eval_every == 0:
                    self._sync_policy()
                    last_eval = self.evaluate()
                    row = self._row("sac", {**stats, **last_eval}, t0)
                    if last_eval["eval_success"] > s["best_eval"]:
                        s["best_eval"] = last_eval["eval_success"]
                        self.policy.save(str(self.run_dir / "best.armadapl"))
                elif s["updates"] % c.log_every == 0:
                    row = self._row("sac", stats, t0)
                if row is not None:
                    self.log.write(row)
                if s["updates"] % c.checkpoint_every == 0:
                    s["last"] = {k: float(v) for k, v in stats.items()}
                    self.policy.save(str(self.run_dir / "policy.armadapl"))
                    t0 = self._checkpoint(t0)
                if s["updates"] >= c.total_updates or self._stop.requested:
                    break
            self._sync_policy()
        if bar is not None:
            bar.close()
        self._sync_policy()
        if self._stop.requested and s["updates"] < c.total_updates:
            self.policy.save(str(self.run_dir / "policy.armadapl"))
            return self._stopped_summary(t0)
        final_eval = self.evaluate() if c.eval_tasks else {}
        self.log.write(self._row("final", {**{k: float(v) for k, v in stats.items()}, **final_eval}, t0))
        if final_eval and final_eval["eval_success"] > s["best_eval"]:
            s["best_eval"] = final_eval["eval_success"]
            self.policy.save(str(self.run_dir / "best.armadapl"))
        self.policy.save(str(self.run_dir / "policy.armadapl"))
        self._checkpoint(t0)
        self.log.close()
        profile = self.profile()
        (self.run_dir / "profile.json").write_text(json.dumps(profile, indent=1))
        return {**_counters(self.state), **final_eval, "profile": profile, "worker_nodes": list(self.rollouts.nodes)}

class _StopOnSignal:
    """While a run trains in the main thread, its first SIGINT or SIGTERM sets ``requested`` (the
    loop then stops at the next update, checkpointed); a second SIGINT raises KeyboardInterrupt.
    The previous handlers come back on exit. Elsewhere (a thread) nothing is installed."""

    def __init__(self):
        self.requested = False
        self._previous = {}

    def __enter__(self) -> "_StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        print(f"\narmada train: {signal.Signals(signum).name}: stopping after the current step, with a checkpoint "
              "(--resume continues; a second Ctrl-C stops at once, back to the last checkpoint)", file=sys.stderr,
              flush=True)

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def train(config="fast", out="runs/default", resume: bool = False, progress: bool = True,
          ray_address: str | None = None, workers: int = 1, **overrides) -> dict:
    """Trains a policy (see the module docstring). ``config`` is a preset name ("paper", "fast"),
    a YAML path or a :class:`TrainConfig`; keyword overrides change single options. With
    ``resume`` the run in ``out`` continues from its latest checkpoint with its saved config
    (``config`` may then be None); overrides, or a config that differs from the saved one, may
    change only :data:`RESUMABLE_CHANGES` (budget and threads).
    With ``ray_address`` (None: no Ray; "" for Ray's default cluster, or an address) the rollouts
    run on ``workers`` Ray actors (:mod:`armada.rollouts`); the learner, its buffers, logs and
    checkpoints stay in this process, and a run may resume with another worker count or without
    Ray. Returns the summary; the policy is ``out/policy.armadapl``."""
    cfg = None
    if config is not None:
        cfg = config if isinstance(config, TrainConfig) else TrainConfig.from_yaml(config)
        if overrides:
            cfg = cfg.replace(**overrides)
    elif overrides:
        if not resume:
            raise ValueError("overrides need a config to change")
        cfg = TrainConfig.from_yaml(Path(out) / "config.yaml").replace(**overrides)
    return Trainer(cfg, out, resume=resume, progress=progress, ray_address=ray_address, workers=workers).run()
