"""A policy behind the safety filter with chosen options, on generated tasks of one team size:
success, collisions, time-outs and the arm actions the filter replaced by yielding and sliding steps. Each
run appends one JSON row to --out.

    python scripts/team_filter.py --policy P.armadapl --arms 4 --temperature 2 --homing 0.05 \
        --lead 2 --resolution 0.05 --yield-step 1 --slide 0.5 --yield-progress 0.005 --out team-filter.jsonl
    python scripts/team_filter.py --smoke       # a tiny run of the shipped policy, for the tests

The tasks are generate_tasks(N, arms=(n, n), seed=S), the set of the imitation study (seed 2000,
300 tasks); the filter is armada.SafetyFilter with the options given, around the policy
(armada.Shielded), evaluated with armada.evaluate on one thread.
"""

from __future__ import annotations

import argparse
import json
import time


def run(policy_path: str | None, arms: int, tasks: int, seed: int, temperature: float, clearance: float,
        scales, options: dict, threads: int = 1, homing: float = 0.0) -> dict:
    """One evaluation: ``policy_path`` (None: the shipped network) sampled at ``temperature`` (0:
    deterministic), its arms homing within ``homing`` m of their targets (armada.Homing; 0: never),
    behind a SafetyFilter(clearance, scales, **options) on ``tasks`` generated tasks of ``arms``
    arms."""
    import armada
    from armada.pretrained import sampled_policy
    policy = sampled_policy(policy_path, temperature)  # 0: the likeliest component, whatever the record says
    safety = armada.SafetyFilter(clearance=clearance, scales=scales, **options)
    shielded = armada.Shielded(armada.Homing(policy, homing) if homing > 0 else policy, safety)
    start = time.perf_counter()
    r = armada.evaluate(shielded, armada.generate_tasks(tasks, arms=(arms, arms), seed=seed), threads=threads,
                        progress=False)
    rec = r.records
    return {"policy": policy_path or "ur5", "arms": arms, "tasks": tasks, "seed": seed, "T": temperature,
            "homing": homing, "clearance": clearance, "scales": list(scales), **options,
            "success": float(rec["success"].mean()), "collided": float(rec["collided"].mean()),
            "timed_out": float(rec["truncated"].mean()), "yields": int(safety.core.yields),
            "slides": int(safety.core.slides),
            "scaled_share": shielded.scaled / max(1, shielded.arm_steps),
            "seconds": round(time.perf_counter() - start, 1)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default=None, help="policy file (default: the shipped policy)")
    p.add_argument("--arms", type=int, default=4)
    p.add_argument("--tasks", type=int, default=300)
    p.add_argument("--seed", type=int, default=2000)
    p.add_argument("--temperature", type=float, default=0.0, help="sample a mixture head's components (0: the likeliest)")
    p.add_argument("--clearance", type=float, default=0.01)
    p.add_argument("--scales", default="1,0.5,0.25", help="the filter's factors, comma-separated")
    p.add_argument("--reach", type=float, default=1.0)
    p.add_argument("--lead", type=float, default=0.0)
    p.add_argument("--resolution", type=float, default=0.0)
    p.add_argument("--yield-step", type=float, default=0.0)
    p.add_argument("--yield-distance", type=float, default=0.05)
    p.add_argument("--yield-tolerance", type=float, default=0.02)
    p.add_argument("--yield-stopped", type=float, default=1e-3, help="inf: yield to moving neighbours too")
    p.add_argument("--yield-progress", type=float, default=0.0,
                   help="m: a neighbour nearer its target by less than this since t-1 counts as stuck too (0: off)")
    p.add_argument("--slide", type=float, default=0.0, help="sliding push (0: off)")
    p.add_argument("--homing", type=float, default=0.0,
                   help="m: an arm this near its target takes the Jacobian baseline's step (armada.Homing; 0: never)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=None, help="JSON lines file to append the row to")
    p.add_argument("--smoke", action="store_true", help="8 two-arm tasks of the shipped policy, every option on")
    a = p.parse_args(argv)
    options = {"reach": a.reach, "lead": a.lead, "resolution": a.resolution, "yield_step": a.yield_step,
               "yield_distance": a.yield_distance, "yield_tolerance": a.yield_tolerance,
               "yield_stopped": a.yield_stopped, "slide": a.slide, "yield_progress": a.yield_progress}
    if a.smoke:
        a.policy, a.arms, a.tasks, a.temperature = None, 2, 8, 0.0
        options.update(lead=2.0, resolution=0.05, yield_step=1.0, slide=0.5, yield_progress=0.005)
        a.homing = 0.05
    row = run(a.policy, a.arms, a.tasks, a.seed, a.temperature, a.clearance,
              [float(s) for s in a.scales.split(",")], options, a.threads, a.homing)
    print(json.dumps(row), flush=True)
    if a.out:
        with open(a.out, "a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
