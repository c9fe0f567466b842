#!/usr/bin/env python3
"""Safety filter decision time per team step, one thread: the plain 1 cm filter against the team
filter (lead 2, resolution 0.05, yield 1, slide 0.5) for teams of 2, 4, 8 and 10 arms.

The states are those of generated static tasks, each stepped for a while by the no-learning
baseline behind the team filter, so that arms are near each other, some are blocked and some
yield or slide. For each state, one call filters every arm's baseline action (the work one env
needs per step); the figure reported is the median over states of that call's time, also per
arm. The team filter's extra work is its checks along each action's way, against the
neighbours' extrapolated joints, and the yielding and sliding steps of the arms that need them.

Usage: python bench/bench_safety.py --out bench/results/safety.json [--smoke]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import armada

from bench_results import machine, write_json

TEAM = {"lead": 2.0, "resolution": 0.05, "yield_step": 1.0, "slide": 0.5}


def states(arms: int, tasks: int, warm_steps: int, seed: int) -> list:
    """(observation, baseline actions) pairs: each task stepped ``warm_steps`` times by the
    baseline behind the team filter."""
    baseline = armada.JacobianBaseline()
    team = armada.SafetyFilter(0.01, **TEAM)
    env = armada.VecEnv(num_envs=tasks, tasks=armada.generate_tasks(tasks, arms=(arms, arms), seed=seed),
                        threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    out = []
    for step in range(warm_steps + 1):  # the states after steps warm_steps // 2 + 1 to warm_steps
        actions = np.array(baseline.act(obs))
        if step > warm_steps // 2:
            out.append(({k: np.array(v) for k, v in obs.items()}, actions))
        if step < warm_steps:
            obs, *_ = env.step(team.filter(obs, actions)[0])
    return out


def time_filter(f: armada.SafetyFilter, pairs: list) -> float:
    """Median seconds of one filter call over the observations of ``pairs`` (one env each)."""
    times = []
    for obs, actions in pairs:
        for e in range(len(actions)):
            one = {k: v[e:e + 1] for k, v in obs.items()}
            a = actions[e:e + 1]
            t0 = time.perf_counter()
            f.filter(one, a)
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/safety.json")
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    a = p.parse_args(argv)
    sizes, tasks, warm = ([2], 2, 6) if a.smoke else ([2, 4, 8, 10], 16, 60)
    rows = []
    for arms in sizes:
        pairs = states(arms, tasks, warm, seed=7000 + arms)
        row = {"arms": arms, "states": len(pairs) * tasks}
        for name, options in (("plain", {}), ("team", TEAM)):
            f = armada.SafetyFilter(0.01, **options)
            time_filter(f, pairs[:1])  # builds and caches the teams' checkers
            t = time_filter(f, pairs)
            row[f"{name}_us_per_step"] = 1e6 * t
            row[f"{name}_us_per_arm"] = 1e6 * t / arms
            if name == "team":
                row["yields"], row["slides"] = int(f.core.yields), int(f.core.slides)
        row["team_over_plain"] = row["team_us_per_step"] / row["plain_us_per_step"]
        rows.append(row)
        print(f"  {arms:2d} arms: plain {row['plain_us_per_step']:8.1f} us/step, team {row['team_us_per_step']:8.1f} "
              f"us/step ({row['team_over_plain']:.2f}x; {row['yields']} yields, {row['slides']} slides)", flush=True)
    result = {"machine": machine(), "threads": 1, "clearance": 0.01, "team_options": TEAM, "rows": rows,
              "smoke": a.smoke}
    write_json(a.out, result)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
