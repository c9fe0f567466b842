"""Soak run: the training loop's rollout rounds for millions of env steps with both replay buffers
cycling, and the process's resident memory sampled along the way.

Each round is the fast preset's: its rollout worker steps 16 envs of 1-4 arms four times with
the shipped ``ur5`` policy's exploratory actions, its failed tasks are planned by the expert (from
their starts and from visited states), and the learner adds the transitions to its replay buffer
and executes the planned demonstrations into its demonstration buffer (``Trainer._collect``, the
code path of ``armada train``). Only the gradient updates are left out, so that millions of env
steps fit in an hour. The buffers are small (``--replay``, ``--demo-buffer``) so that they fill
early and then overwrite their oldest transitions for the rest of the run: a leak in the env, the
expert, the buffers or the bindings shows as resident memory that keeps growing after they are
full.

    python bench/bench_soak.py --env-steps 10000000 --out bench/results/soak.json --plot bench/results/soak.png
    python bench/bench_soak.py --smoke --out /tmp/soak.json

The result holds the curve (env steps, seconds, resident MB, buffer sizes) and its summary: the
resident memory when both buffers were first full, at the end, the largest, and the slope of a
least-squares line through the samples after the buffers filled (MB per million env steps).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np


def resident_mb() -> float:
    """This process's resident set size (MB), from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(env_steps: int, replay: int, demo_buffer: int, samples: int, progress: bool = True,
         partial=None) -> dict:
    import armada
    from armada.rollouts import rollout_group
    from armada.train import Trainer, TrainConfig
    from tqdm import tqdm

    config = TrainConfig.from_yaml("fast")
    config.replay, config.demo_buffer = int(replay), int(demo_buffer)
    config.torch_threads, config.env_threads = 1, 1
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, Path(out) / "soak", progress=False)
        trainer.policy = armada.pretrained_policy("ur5")  # act as the shipped policy does
        trainer.rollouts = rollout_group(trainer.config, 1, None, trainer.env)
        every = max(1, env_steps // max(1, samples))
        curve, next_sample = [], 0
        t0 = time.perf_counter()
        bar = tqdm(total=env_steps, unit="step", desc="soak", disable=not progress, mininterval=5)
        try:
            while True:
                steps = trainer.state["env_steps"]
                if steps >= next_sample or steps >= env_steps:
                    curve.append({"env_steps": int(steps), "seconds": round(time.perf_counter() - t0, 2),
                                  "rss_mb": round(resident_mb(), 2), "replay": len(trainer.replay),
                                  "demonstrations": len(trainer.demos), "episodes": int(trainer.state["episodes"]),
                                  "expert_stored": int(trainer.state["expert_stored"])})
                    next_sample = steps + every
                    if partial is not None:  # the curve so far survives a stopped run
                        partial(summarize(curve, replay, demo_buffer))
                if steps >= env_steps:
                    break
                trainer.collect_round()
                bar.update(trainer.state["env_steps"] - steps)
        finally:
            bar.close()
            trainer.rollouts.close()
    return summarize(curve, replay, demo_buffer)


def summarize(curve: list, replay: int, demo_buffer: int) -> dict:
    """The result of a (possibly unfinished) soak from its curve."""
    full = next((p for p in curve if p["replay"] >= replay and p["demonstrations"] >= demo_buffer), None)
    after = [p for p in curve if full is not None and p["env_steps"] >= full["env_steps"]]
    slope = None
    if len(after) >= 3:
        x = np.array([p["env_steps"] for p in after], float) / 1e6
        y = np.array([p["rss_mb"] for p in after], float)
        slope = float(np.polyfit(x, y, 1)[0])
    seconds = curve[-1]["seconds"]
    return {"env_steps": curve[-1]["env_steps"], "seconds": seconds,
            "env_steps_per_second": round(curve[-1]["env_steps"] / seconds, 1) if seconds else None,
            "episodes": curve[-1]["episodes"], "expert_stored": curve[-1]["expert_stored"],
            "replay_capacity": int(replay), "demo_capacity": int(demo_buffer),
            "buffers_full_at_env_steps": full["env_steps"] if full else None,
            "rss_mb_when_full": full["rss_mb"] if full else None, "rss_mb_end": curve[-1]["rss_mb"],
            "rss_mb_max_after_full": max(p["rss_mb"] for p in after) if after else None,
            "rss_slope_mb_per_million_steps_after_full": None if slope is None else round(slope, 3),
            "curve": curve}


def plot(result: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    c = result["curve"]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot([p["env_steps"] / 1e6 for p in c], [p["rss_mb"] for p in c], lw=1.5)
    if result["buffers_full_at_env_steps"] is not None:
        ax.axvline(result["buffers_full_at_env_steps"] / 1e6, color="grey", ls="--", lw=1)
        ax.text(result["buffers_full_at_env_steps"] / 1e6, ax.get_ylim()[0], " buffers full", va="bottom", fontsize=8)
    ax.set_xlabel("env steps (millions)")
    ax.set_ylabel("resident memory (MB)")
    ax.set_title("soak: the fast preset's rollout rounds, buffers cycling")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-steps", type=int, default=10_000_000)
    p.add_argument("--replay", type=int, default=200_000, help="replay buffer capacity (transitions)")
    p.add_argument("--demo-buffer", type=int, default=200_000, help="demonstration buffer capacity (transitions)")
    p.add_argument("--samples", type=int, default=200, help="points of the memory curve")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--plot", type=Path, default=None, help="PNG of the memory curve")
    p.add_argument("--smoke", action="store_true", help="a seconds-long run with tiny buffers")
    a = p.parse_args(argv)
    if a.smoke:
        a.env_steps, a.replay, a.demo_buffer, a.samples = 3_000, 2_000, 500, 10
    a.out.parent.mkdir(parents=True, exist_ok=True)
    info = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(), "threads": 1,
                        "python": platform.python_version()},
            "command": "python bench/bench_soak.py " + ("--smoke" if a.smoke else
                                                       f"--env-steps {a.env_steps} --replay {a.replay} "
                                                       f"--demo-buffer {a.demo_buffer}")}

    def write(result: dict, finished: bool) -> None:
        a.out.write_text(json.dumps({**result, **info, "finished": finished}, indent=1) + "\n")

    result = soak(a.env_steps, a.replay, a.demo_buffer, a.samples, progress=not a.smoke,
                  partial=lambda r: write(r, False))
    write(result, True)
    if a.plot is not None:
        plot(result, a.plot)
    summary = {k: v for k, v in result.items() if k != "curve"}
    print(json.dumps(summary))
    if a.smoke and (result["buffers_full_at_env_steps"] is None or len(result["curve"]) < 3):
        raise SystemExit("soak smoke: the buffers never filled or the curve is empty")


if __name__ == "__main__":
    main()
