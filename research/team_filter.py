"""A policy run as a planner spec (armada.PlannerSpec: sampling, homing, safety filter) on
generated tasks of one team size: success, collisions, time-outs and the arm actions the filter
scaled, or replaced by yielding and sliding steps. Each run appends one JSON row to --out.

    python research/team_filter.py --policy P.armadapl --arms 4 --spec ur5 --safety-yield-distance 0.05 \
        --out team-filter.jsonl
    python research/team_filter.py --smoke       # a tiny run of the shipped planner, for the tests

The tasks are generate_tasks(N, arms=(n, n), seed=S), the set of the imitation study (seed 2000,
300 tasks); the planner is the policy built by the spec (--spec: a spec file, a shipped policy's
name or none, changed by the flags; default: the shipped policy's spec), evaluated with
armada.evaluate on one thread.
"""

from __future__ import annotations

import argparse
import json
import time


def run(policy_path: str | None, arms: int, tasks: int, seed: int, spec, threads: int = 1) -> dict:
    """One evaluation: ``policy_path`` (None: the shipped network) run as ``spec`` (an
    armada.PlannerSpec with a safety filter) on ``tasks`` generated tasks of ``arms`` arms."""
    import armada
    from armada.pretrained import load_planner
    if spec.safety is None:
        raise ValueError("expected a planner spec with a safety filter")
    planner = load_planner(policy_path, spec)
    start = time.perf_counter()
    r = armada.evaluate(planner, armada.generate_tasks(tasks, arms=(arms, arms), seed=seed), threads=threads,
                        progress=False)
    rec = r.records
    return {"policy": policy_path or "ur5", "arms": arms, "tasks": tasks, "seed": seed, "spec": spec.to_dict(),
            "success": float(rec["success"].mean()), "collided": float(rec["collided"].mean()),
            "timed_out": float(rec["truncated"].mean()), "yields": int(planner.safety.core.yields),
            "slides": int(planner.safety.core.slides),
            "scaled_share": planner.scaled / max(1, planner.arm_steps),
            "changed_share": planner.changed / max(1, planner.arm_steps),
            "seconds": round(time.perf_counter() - start, 1)}


def main(argv=None) -> None:
    import armada
    from armada.pretrained import pretrained_spec
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default=None, help="policy file (default: the shipped policy)")
    p.add_argument("--arms", type=int, default=4)
    p.add_argument("--tasks", type=int, default=300)
    p.add_argument("--seed", type=int, default=2000)
    armada.PlannerSpec.add_arguments(p)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=None, help="JSON lines file to append the row to")
    p.add_argument("--smoke", action="store_true", help="8 two-arm tasks of the shipped planner, deterministic")
    a = p.parse_args(argv)
    spec = armada.PlannerSpec.from_arguments(a, pretrained_spec()) or pretrained_spec()
    if a.smoke:
        a.policy, a.arms, a.tasks = None, 2, 8
        spec = spec.replace(temperature=0.0)
    row = run(a.policy, a.arms, a.tasks, a.seed, spec, a.threads)
    print(json.dumps(row), flush=True)
    if a.out:
        with open(a.out, "a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
