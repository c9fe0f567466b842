"""A training run's directory on disk: its config (``config.yaml``, checked against a resumed
run's), its checkpoints (each a fresh directory that ``checkpoints/latest`` then points to, so
that a kill -9 loses at most one interval) and the small state a fresh machine needs to continue
it (:func:`export_state`)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .train_config import TrainConfig

#: Options a resumed run may change: its budget and the threads it runs on, never what it learns.
RESUMABLE_CHANGES = ("torch_threads", "env_threads", "time_limit", "total_updates", "total_env_steps", "checkpoint_every",
                     "keep_checkpoints", "checkpoint_demonstrations")

#: The files of a run that a fresh machine needs to continue it (the rest is rebuilt): paths
#: relative to the run directory, the latest checkpoint's name standing for <latest>.
SMALL_STATE = ("config.yaml", "log.csv", "checkpoints/latest", "checkpoints/<latest>/sac.pt",
               "checkpoints/<latest>/state.json")


def _write_config(config: TrainConfig, path: Path) -> None:
    import yaml
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    os.replace(tmp, path)


def open_run(config: TrainConfig | None, run_dir: Path, resume: bool) -> TrainConfig:
    """The config of the run in ``run_dir``. A new run (``resume`` False) needs ``config`` and a
    directory that holds no run; its config.yaml is written. A resumed run keeps its saved
    config; a ``config`` given with it may differ from it only in :data:`RESUMABLE_CHANGES`, and
    the changes are saved for the next resume."""
    saved = run_dir / "config.yaml"
    if resume:
        if not saved.exists():
            raise FileNotFoundError(f"{run_dir} holds no run to resume (no config.yaml)")
        stored = TrainConfig.from_yaml(saved)
        if config is None:
            return stored
        changed = {k for k, v in config.to_dict().items() if stored.to_dict()[k] != v}
        if changed - set(RESUMABLE_CHANGES):
            raise ValueError(f"{run_dir} was started with another config (differs in "
                             f"{sorted(changed - set(RESUMABLE_CHANGES))}); resume it without one, or change "
                             f"only {list(RESUMABLE_CHANGES)}")
        if changed:  # budget and resources only: recorded for the next resume
            _write_config(config, saved)
        return config
    if config is None:
        raise ValueError("expected a TrainConfig for a new run")
    if saved.exists():
        raise FileExistsError(f"{run_dir} already holds a run; pass resume=True (--resume) or another out")
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_config(config, saved)
    return config


class Checkpoints:
    """The checkpoints of a run: ``root`` (the run's ``checkpoints/``) holds one directory per
    checkpoint and a ``latest`` file naming the newest; ``keep`` are kept."""

    def __init__(self, root: Path, keep: int):
        self.root = Path(root)
        self.keep = int(keep)

    def latest(self) -> Path | None:
        """The newest checkpoint's directory; None before the first."""
        latest = self.root / "latest"
        return self.root / latest.read_text().strip() if latest.exists() else None

    def save(self, name: str, write) -> Path:
        """Calls ``write(directory)`` on a fresh temporary directory, renames it to ``name``,
        points ``latest`` at it (atomically) and removes the oldest beyond ``keep``."""
        self.root.mkdir(exist_ok=True)
        tmp = self.root / (name + ".tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        write(tmp)
        final = self.root / name
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        latest_tmp = self.root / "latest.tmp"
        latest_tmp.write_text(name)
        os.replace(latest_tmp, self.root / "latest")
        kept = sorted(p for p in self.root.iterdir()
                      if p.is_dir() and p.name.startswith("ckpt-") and p.suffix != ".tmp")
        for old in kept[:-self.keep]:
            if old.name != name:
                shutil.rmtree(old, ignore_errors=True)
        return final


def export_state(run, dest) -> list:
    """Copies the small state of the run in ``run`` (networks, optimisers, targets, counters,
    curriculum level, random streams, the log: :data:`SMALL_STATE`, a few MB) to ``dest``, to
    commit at the end of a working step. ``train(None, out=dest, resume=True)`` continues it on
    any machine: the buffers are rebuilt (warm-start demonstrations replanned, the replay buffer
    refilled by new rollouts). Returns the files written."""
    run, dest = Path(run), Path(dest)
    latest = run / "checkpoints" / "latest"
    if not latest.exists():
        raise FileNotFoundError(f"{run} holds no checkpoint to export")
    name = latest.read_text().strip()
    written = []
    for rel in SMALL_STATE:
        rel = rel.replace("<latest>", name)
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        shutil.copyfile(run / rel, tmp)
        os.replace(tmp, target)
        written.append(target)
    return written
