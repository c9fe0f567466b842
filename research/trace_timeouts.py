"""Where a team planner's time-outs are left: every arm short of its target when its episode
timed out, with how near it came, how far it moved in its last steps and how often the safety
filter changed its actions. The numbers of imitation.md ("Homing near the target") come from it.

    python research/trace_timeouts.py --policy docs/results/training/mix4-clone.armadapl --arms 4 \\
        --spec ur5 --safety-yield-distance 0.05 --seed 2000
    python research/trace_timeouts.py --smoke     # a tiny run, for the tests

The tasks are generate_tasks(N, arms=(n, n), seed=S), stepped through armada.VecEnv (16 envs, one
thread) with the policy run as the planner spec of the flags (armada.PlannerSpec; default: the
shipped policy's spec), its filter applied apart so that its factors are traced. It prints one line per time-out and a
summary, and with --out appends the summary as a JSON row.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def trace(planner, safety, tasks, window: int = 100, config=None) -> dict:
    """Runs ``planner`` behind ``safety`` (an armada.SafetyFilter) on every task of ``tasks`` (env
    ``config``; None: the default) and returns, for each episode that timed out, each short arm's
    outcome (:func:`short_arms`), and the episode counts."""
    import armada
    total = len(tasks)
    num_envs = min(16, total)
    env = armada.VecEnv(num_envs=num_envs, tasks=tasks, config=config, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    history = [[] for _ in range(num_envs)]
    fresh = np.zeros(num_envs, bool)
    recorded = np.zeros(total, bool)
    timed_out, collided = {}, 0
    while not recorded.all():
        actions, factors = safety.filter(obs, planner.act(obs))
        q = np.array(env.core.joint_positions)
        obs, _, term, trunc, info = env.step(actions)
        for e in range(num_envs):
            if fresh[e]:
                history[e] = []
            n = int(info["num_arms"][e])
            history[e].append((q[e, :n].copy(), factors[e, :n].copy(), np.array(info["position_error"][e][:n]),
                               np.array(info["orientation_error"][e][:n])))
        for e in np.flatnonzero((term | trunc) & ~fresh):
            k = int(info["task_index"][e])
            if k >= total or recorded[k]:
                continue
            recorded[k] = True
            if trunc[e]:
                joints, factor, error, turn = (np.stack(x) for x in zip(*history[e]))
                timed_out[k] = short_arms(joints, factor, error, turn, window)
            elif not info["success"][e]:
                collided += 1
        fresh = term | trunc
    return {"tasks": total, "timed_out": timed_out, "collided": collided}


def short_arms(joints, factor, error, turn, window: int = 100, tolerance=(0.02, 0.1)) -> list[dict]:
    """The arms not within ``tolerance`` (m, rad) of their targets at an episode's last step, from
    its per-step joints (T, n, 6), filter factors (T, n) and position / orientation errors (T, n):
    each arm's final errors, its nearest approach, its joint travel over the last ``window``
    steps (rad), and the shares of those steps the filter held it still (factor 0) or scaled it."""
    at = (error[-1] < tolerance[0]) & (turn[-1] < tolerance[1])
    last = slice(-window, None)
    travel = np.abs(np.diff(joints[last], axis=0)).sum(axis=(0, 2))
    held = (factor[last] == 0).mean(axis=0)
    scaled = (factor[last] < 1).mean(axis=0)
    return [{"arm": int(i), "error": float(error[-1, i]), "orientation_error": float(turn[-1, i]),
             "nearest": float(error[:, i].min()), "travel": float(travel[i]), "held": float(held[i]),
             "scaled": float(scaled[i])} for i in np.flatnonzero(~at)]


def summarize(result: dict) -> dict:
    """Counts over the short arms of :func:`trace`: within 5 / 10 cm at the end, within 5 cm at
    some step, untouched by the filter (under 5% of their last steps scaled) and their median
    travel, held still (factor 0 in over 90% of them)."""
    arms = [a for episode in result["timed_out"].values() for a in episode]
    untouched = [a for a in arms if a["scaled"] < 0.05]
    return {"tasks": result["tasks"], "timed_out": len(result["timed_out"]), "collided": result["collided"],
            "short_arms": len(arms), "within_5cm": sum(a["error"] < 0.05 for a in arms),
            "within_10cm": sum(a["error"] < 0.10 for a in arms),
            "came_within_5cm": sum(a["nearest"] < 0.05 for a in arms),
            "untouched": len(untouched),
            "untouched_median_travel": float(np.median([a["travel"] for a in untouched])) if untouched else 0.0,
            "held": sum(a["held"] > 0.9 for a in arms)}


def main(argv=None) -> None:
    import armada
    from armada.pretrained import load_planner, pretrained_spec
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default=None, help="policy file (default: the shipped network)")
    p.add_argument("--arms", type=int, default=4)
    p.add_argument("--tasks", type=int, default=300)
    p.add_argument("--seed", type=int, default=2000)
    armada.PlannerSpec.add_arguments(p)
    p.add_argument("--window", type=int, default=100, help="last steps of a time-out that travel and shares cover")
    p.add_argument("--out", default=None, help="JSON lines file to append the summary row to")
    p.add_argument("--smoke", action="store_true", help="12 four-arm tasks of the shipped network, 60 steps each")
    a = p.parse_args(argv)
    spec = armada.PlannerSpec.from_arguments(a, pretrained_spec()) or pretrained_spec()
    if spec.safety is None:
        p.error("expected a planner spec with a safety filter (the trace reads its factors)")
    planner = load_planner(a.policy, spec.replace(safety=None))  # sampled and homing; the filter apart
    safety = spec.safety_filter()
    tasks = armada.generate_tasks(12 if a.smoke else a.tasks, arms=(a.arms, a.arms), seed=a.seed)
    config = None
    if a.smoke:  # short episodes, so that some time out
        config = armada.EnvConfig()
        config.max_steps = 60
        a.window = min(a.window, 30)
    result = trace(planner, safety, tasks, a.window, config)
    for k, arms in sorted(result["timed_out"].items()):
        print(f"task {k}: " + "; ".join(
            f"arm {x['arm']} {100 * x['error']:.1f} cm {x['orientation_error']:.2f} rad "
            f"(nearest {100 * x['nearest']:.1f} cm), "
            f"travel {x['travel']:.1f} rad, held {x['held']:.2f}, scaled {x['scaled']:.2f}" for x in arms))
    row = {"policy": a.policy or "ur5", "arms": a.arms, "seed": a.seed, "spec": spec.to_dict(), **summarize(result)}
    print(json.dumps(row), flush=True)
    if a.out:
        with open(a.out, "a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
