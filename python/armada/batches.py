"""Training batches drawn from two replay buffers, a share from each: the demonstrations beside
the replay buffer in training (:class:`RunBuffers`, a :class:`armada.train.Trainer`'s), the labels
the safety filter changed beside the rest in distillation (:func:`armada.distill.distill`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import _core


def mixed_batch(main, extra, size: int, fraction: float) -> dict:
    """A batch of ``size`` transitions, ``round(size * fraction)`` of them from the buffer
    ``extra`` (when it is given and holds any) and the rest from ``main`` (all of them from
    ``extra`` when ``main`` is empty). The rows of ``extra`` come first; every key of
    :meth:`armada._core.ReplayBuffer.sample` is there, the sequences padded to the longer of the
    two buffers' lengths, and ``"extra"`` flags the rows drawn from ``extra`` (1.0) per row."""
    take = int(round(size * fraction)) if extra is not None and len(extra) else 0
    if not len(main):
        if not take:
            raise ValueError("both buffers are empty")
        take = size
    if take == 0:
        batch = main.sample(size)
        batch["extra"] = np.zeros(size, np.float32)
        return batch
    parts = [extra.sample(take)] + ([main.sample(size - take)] if take < size else [])
    width = max(p["obs"].shape[1] for p in parts)
    out = {}
    for key in parts[0]:
        arrays = [p[key] for p in parts]
        if key in ("obs", "next_obs"):
            arrays = [np.pad(a, ((0, 0), (0, width - a.shape[1]), (0, 0))) for a in arrays]
        out[key] = np.concatenate(arrays)
    out["extra"] = np.concatenate([np.ones(take, np.float32), np.zeros(size - take, np.float32)])
    return out


class RunBuffers:
    """A training run's buffers for ``config`` (a :class:`armada.TrainConfig`): ``replay`` (its
    transitions, ``config.replay`` of them) and ``demos`` (the demonstrations' own buffer of
    ``config.demo_buffer``, or None when they go to the replay buffer)."""

    def __init__(self, config):
        # A transition holds two sequences of at most arms[1] elements each.
        per = 2 * int(config.arms[1])
        c = config
        self.replay = _core.ReplayBuffer(c.replay, c.replay * per, seed=c.seed)
        self.demos = _core.ReplayBuffer(c.demo_buffer, c.demo_buffer * per, seed=c.seed + 1) if c.demo_buffer else None

    def batch(self, size: int, demo_fraction: float) -> dict:
        """A training batch: ``demo_fraction`` of it from the demonstration buffer when there is
        one and it holds data, the rest from the replay buffer; a "demonstration" flag per row."""
        batch = mixed_batch(self.replay, self.demos, size, demo_fraction)
        batch["demonstration"] = batch.pop("extra")
        return batch

    def save(self, directory: Path, demonstrations: bool = True) -> None:
        """Writes replay.bin (and demos.bin, with ``demonstrations``) into ``directory``."""
        self.replay.save(str(directory / "replay.bin"))
        if self.demos is not None and demonstrations:
            self.demos.save(str(directory / "demos.bin"))

    def streams(self) -> dict:
        """The buffers' sampling streams, as the loop state keeps them (replay_rng, demo_rng)."""
        return {"replay_rng": self.replay.rng_state,
                "demo_rng": self.demos.rng_state if self.demos is not None else None}

    def restore(self, ckpt: Path, state: dict) -> None:
        """Loads checkpoint ``ckpt``'s buffers with their sampling streams from ``state`` (the loop
        state it saved), where it holds them. The buffers are bulk data: a checkpoint carried to a
        fresh machine without them (see :func:`armada.checkpoints.export_state`) rebuilds them. The
        warm-start demonstrations are replanned from their keys (``state["prefilled"]`` is
        cleared); the replay buffer refills from new rollouts (warmup transitions before the next
        update); on-failure and DAgger demonstrations come anew from the policy's failures."""
        rebuilt = False
        if (ckpt / "replay.bin").exists():
            self.replay.load(str(ckpt / "replay.bin"))
            self.replay.rng_state = state["replay_rng"]
        else:
            rebuilt = True
        if self.demos is not None:
            if (ckpt / "demos.bin").exists():
                self.demos.load(str(ckpt / "demos.bin"))
                self.demos.rng_state = state["demo_rng"]
            else:
                rebuilt = True
                state["prefilled"] = False
        if rebuilt:
            state["rebuilt_buffers"] = state.get("rebuilt_buffers", 0) + 1
