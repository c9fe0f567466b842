"""How often the default (native) checker needs an exact polytope test: the share of collision
queries that ran one (and the share that ran a GJK search, the expensive kind), on uniform
configurations of sampled teams and along episodes of the shipped policy and of the Jacobian
baseline, per team size. The capsules are the broad phase; a query runs an exact test only
where they find a contact that neither the joint-space bounds of the self pairs nor the links'
boxes rule out.

    python bench/bench_confirmations.py                      # 1-4 and 8 arms, 200 tasks each
    python bench/bench_confirmations.py --out bench/results/confirmations.json
    python bench/bench_confirmations.py --smoke              # seconds
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def uniform_share(tasks, per_task: int, spread: float, seed: int) -> dict:
    """The share of queries with an exact test over ``per_task`` configurations per task's team:
    each joint uniform within +-spread rad of home (spread pi: the whole turn)."""
    import armada
    rng = np.random.default_rng(seed)
    home = np.asarray(armada.ArmModel.ur5().home)
    checks = exact = gjk = colliding = 0
    for k in range(len(tasks)):
        task = tasks[k]
        team = armada.Team(np.asarray(task.base_poses))
        checker = armada.CollisionChecker(team)
        n = team.size
        Q = home + rng.uniform(-spread, spread, size=(per_task, n, 6))
        for q in Q:
            colliding += bool(checker.in_collision(q))
        checks += checker.checks
        exact += checker.exact_queries
        gjk += checker.gjk_queries
    return {"queries": int(checks), "exact_share": exact / max(checks, 1), "gjk_share": gjk / max(checks, 1),
            "colliding": colliding / max(checks, 1)}


def episode_share(policy, tasks) -> dict:
    """The share of the env's queries with an exact test along one episode per task."""
    from armada.episodes import run_episodes
    out = run_episodes(policy, tasks)
    q = out["collision_queries"]
    return {"queries": q["checks"], "exact_share": q["exact"] / max(q["checks"], 1),
            "gjk_share": q["gjk"] / max(q["checks"], 1), "success": out["success_rate"]}


def main(argv=None) -> None:
    import armada
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", default="1,2,3,4,8", help="team sizes, comma separated")
    p.add_argument("--tasks", type=int, default=200, help="tasks per team size")
    p.add_argument("--per-task", type=int, default=50, help="uniform configurations per task's team")
    p.add_argument("--seed", type=int, default=2000)
    p.add_argument("--out", default=None, help="JSON file to write the rows to")
    p.add_argument("--smoke", action="store_true", help="a tiny run of every path")
    a = p.parse_args(argv)
    if a.smoke:
        a.arms, a.tasks, a.per_task = "1,2", 4, 3
    sizes = [int(x) for x in a.arms.split(",")]
    policy = armada.pretrained_policy()
    baseline = armada.JacobianBaseline()
    rows = []
    t0 = time.perf_counter()
    for n in sizes:
        tasks = armada.generate_tasks(a.tasks, arms=(n, n), seed=a.seed)
        row = {"arms": n, "tasks": a.tasks,
               "uniform_near_home": uniform_share(tasks, a.per_task, 0.6, a.seed),
               "uniform_full_turn": uniform_share(tasks, a.per_task, np.pi, a.seed + 1)}
        if n <= 4 or a.smoke:
            row["policy_episodes"] = episode_share(policy, tasks)
        row["baseline_episodes"] = episode_share(baseline, tasks)
        rows.append(row)
        parts = [f"{k.replace('_', ' ')} {100 * v['exact_share']:.1f}% (GJK {100 * v['gjk_share']:.1f}%)"
                 for k, v in row.items() if isinstance(v, dict)]
        print(f"{n} arms: " + ", ".join(parts), flush=True)
    result = {"benchmark": "exact confirmations of the native checker",
              "machine": platform.processor() or platform.machine(), "threads": 1,
              "seconds": round(time.perf_counter() - t0, 1), "seed": a.seed, "rows": rows}
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
