"""A training run's log: ``log.csv`` (one row per ``log_every`` updates, and TensorBoard events
when tensorboardX is installed), read back by :func:`load_log` and drawn by
:func:`plot_learning_curves`."""

from __future__ import annotations

import csv
import math
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

#: Where a run's wall time goes (state["profile"], seconds summed over resumes): gradient updates,
#: batch sampling, the policy's exploratory actions, the planner's homing and safety filter (config planner), env steps,
#: replay insertion, expert planning and execution (on failure and the prefill), DAgger rounds,
#: held-out evaluations, checkpoints and policy synchronisation; the rest of the wall time is the
#: Python loop itself.
PROFILE_PARTS = ("updates", "sampling", "act", "safety", "env", "buffer", "expert", "dagger", "eval", "checkpoint",
                 "sync", "rollouts")


#: The columns of log.csv.
LOG_FIELDS = ["phase", "updates", "env_steps", "transitions", "episodes", "wall_time", "train_success",
              "train_collision", "curriculum_level", "position_tolerance", "eval_success", "eval_collision",
              "critic_loss", "actor_loss", "bc_loss", "q_mean", "log_prob", "replay", "demonstrations",
              "expert_planned", "expert_stored", "eval_success_1", "eval_success_2", "eval_success_3",
              "eval_success_4"]


class RunLog:
    """log.csv (and TensorBoard events when tensorboardX is installed), cut back to a checkpoint's
    row count on resume."""

    def __init__(self, run: Path, keep_rows: int | None):
        self.path = run / "log.csv"
        rows = []
        if keep_rows is not None and self.path.exists():
            with open(self.path, newline="") as f:
                rows = list(csv.DictReader(f))[:keep_rows]
        self.rows = len(rows)
        self.file = open(self.path, "w", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=LOG_FIELDS)
        self.writer.writeheader()
        self.writer.writerows(rows)
        self.file.flush()
        try:
            from tensorboardX import SummaryWriter
            self.tb = SummaryWriter(str(run / "tensorboard"))
        except ImportError:
            self.tb = None

    def write(self, row: dict) -> None:
        """Appends a row (the columns of :data:`LOG_FIELDS` it has; the rest empty)."""
        self.writer.writerow({k: row.get(k, "") for k in LOG_FIELDS})
        self.file.flush()
        self.rows += 1
        if self.tb is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k not in ("updates", "phase"):
                    self.tb.add_scalar(k, v, row["env_steps"])

    def close(self) -> None:
        """Closes the file and the TensorBoard writer."""
        self.file.close()
        if self.tb is not None:
            self.tb.close()


class Profile:
    """Where a run's wall time goes: seconds by part (:data:`PROFILE_PARTS`) summed into the run
    state's ``"profile"`` (``state``, the loop state that checkpoints keep)."""

    def __init__(self, state: dict):
        self.state = state
        self._inside = False

    @contextmanager
    def timed(self, part: str):
        """Adds the block's wall time to the part. A timed block inside another (the policy
        synchronisation of a DAgger round) counts for the outer one only, so the parts never
        overlap."""
        if self._inside:
            yield
            return
        self._inside = True
        t = time.perf_counter()
        try:
            yield
        finally:
            self._inside = False
            seconds = self.state.setdefault("profile", {})
            seconds[part] = seconds.get(part, 0.0) + time.perf_counter() - t

    def summary(self, wall: float) -> dict:
        """Seconds and share of ``wall`` by part, the rest as "python" (the loop itself)."""
        prof = dict(self.state.get("profile", {}))
        prof["python"] = max(0.0, wall - sum(prof.values()))
        return {k: {"seconds": round(v, 4), "share": round(v / wall, 4) if wall else 0.0} for k, v in prof.items()}


def load_log(run) -> dict:
    """A run's log.csv as numpy arrays by column (empty cells are NaN; "phase" stays strings)."""
    with open(Path(run) / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    out = {}
    for k in LOG_FIELDS:
        if k == "phase":
            out[k] = np.array([r[k] for r in rows])
        else:
            out[k] = np.array([float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows])
    return out


def plot_learning_curves(runs: dict, path=None, per_size: bool | None = None):
    """Success against env steps and against wall time for runs {label: run directory}: the
    training success (at the curriculum's tolerance, last 100 episodes) and the held-out success
    at 2 cm / 0.1 rad (from the end of the warm start, marked by a dotted line, on), and with
    ``per_size`` (default: for a single run) for a run on a team-size mix, the held-out success of
    each team size (dashed). Returns the matplotlib figure (saved to ``path`` when given)."""
    if per_size is None:
        per_size = len(runs) == 1
    import matplotlib
    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, run in runs.items():
        log = load_log(run)
        sac = ~np.isin(log["phase"], ("bc", "dagger"))
        ev = ~np.isnan(log["eval_success"])  # the warm start's evaluation (a "bc" row) included
        for ax, x in zip(axes, ("env_steps", "wall_time")):
            xs = log[x] if x == "env_steps" else log[x] / 3600.0
            line, = ax.plot(xs[sac], log["train_success"][sac], alpha=0.5, label=f"{label}: training (curriculum)")
            ax.plot(xs[ev], log["eval_success"][ev], "o-", color=line.get_color(), label=f"{label}: held-out 2 cm")
            sizes = [n for n in range(1, 5) if per_size and np.isfinite(log[f"eval_success_{n}"][ev]).any()]
            for k, n in enumerate(sizes if len(sizes) > 1 else []):
                # One run: a colour per team size; several: the run's colour, a marker per size.
                color = plt.cm.viridis(k / max(1, len(sizes) - 1) * 0.85) if len(runs) == 1 else line.get_color()
                ax.plot(xs[ev], log[f"eval_success_{n}"][ev], ls="--", marker="vs^D"[(n - 1) % 4], ms=3, lw=0.8,
                        color=color, label=f"{label}: held-out, {n} arm{'s' if n > 1 else ''}")
            if (~sac).any():  # where the warm start (demonstrations, cloning) ended
                ax.axvline(xs[~sac][-1], color=line.get_color(), ls=":", lw=1)
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("wall time (h)")
    for ax in axes:
        ax.set_xlim(left=0)
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
