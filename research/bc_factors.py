"""The imitation-stage factor study of the learning issue: behaviour cloning on k-arm expert
demonstrations, one factor changed at a time, every run on the same training tasks, held-out
tasks and update budget. Each run appends one JSON line to ``--out``; ``--table`` prints them as
markdown.

    python research/bc_factors.py --arms 2 --runs raw relative       # two runs
    python research/bc_factors.py --table docs/results/training/bc-factors.jsonl
    python research/bc_factors.py --smoke                             # a seconds-long check
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


REL = ("relative_target",)
# name -> (description, BCOptions changes, extra: train tasks multiplier / action conversion)
RUNS = {
    "raw": ("the paper's 107 floats", {}),
    "relative": ("+ target relative to the end effector", {"features": REL}),
    "sincos": ("+ joint sin/cos", {"features": ("joint_sincos",)}),
    "relative+sincos": ("+ both", {"features": REL + ("joint_sincos",)}),
    "relative-h256": ("relative, LSTM 256", {"features": REL, "hidden": 256}),
    "relative-2x-updates": ("relative, twice the updates", {"features": REL, "_updates": 2.0}),
    "relative-3x-tasks": ("relative, 3x the demonstrations", {"features": REL, "_tasks": 3.0}),
    "relative-dagger": ("relative + DAgger (expert labels for visited states)",
                        {"features": REL, "dagger_rounds": 4, "_dagger": True}),
    "raw-dagger": ("raw + DAgger", {"dagger_rounds": 4, "_dagger": True}),
    "relative+sincos-dagger": ("relative + sin/cos + DAgger", {"features": REL + ("joint_sincos",), "dagger_rounds": 4,
                                                                "_dagger": True}),
    "relative-dagger-recent": ("relative + DAgger, half the states from the last 20 steps",
                               {"features": REL, "dagger_rounds": 4, "dagger_window": 20, "_dagger": True}),
    "relative-dagger-shortcut": ("relative + DAgger, shortcut expert paths",
                                 {"features": REL, "dagger_rounds": 4, "shortcut": True, "_dagger": True}),
    "relative-dagger-shortcut-clear2": ("relative + DAgger, shortcut paths keeping 2 cm between arms",
                                        {"features": REL, "dagger_rounds": 4, "shortcut": True, "clearance": 0.02,
                                         "_dagger": True}),
    "relative-dagger-shortcut-clear5": ("relative + DAgger, shortcut paths keeping 5 cm between arms",
                                        {"features": REL, "dagger_rounds": 4, "shortcut": True, "clearance": 0.05,
                                         "_dagger": True}),
    "relative-dagger-shortcut-h256": ("relative + DAgger, shortcut paths, LSTM 256",
                                      {"features": REL, "hidden": 256, "dagger_rounds": 4, "shortcut": True,
                                       "_dagger": True}),
    "relative-dagger-shortcut-h256-8": ("relative + DAgger (8 rounds), shortcut paths, LSTM 256",
                                        {"features": REL, "hidden": 256, "dagger_rounds": 8, "shortcut": True,
                                         "_dagger": True}),
    "relative-dagger-shortcut-h256-best4": ("relative + DAgger, shortest of 4 shortcut paths, LSTM 256",
                                            {"features": REL, "hidden": 256, "dagger_rounds": 4, "shortcut": True,
                                             "attempts": 4, "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-clear2": ("relative + DAgger, shortest of 4 shortcut paths keeping 2 cm "
                                                   "between arms, LSTM 256",
                                                   {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                    "shortcut": True, "attempts": 4, "clearance": 0.02,
                                                    "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-priority": ("relative + DAgger, of 4 shortcut paths the one in which the arms "
                                                     "with the farthest to go move most directly, LSTM 256",
                                                     {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                      "shortcut": True, "attempts": 4, "arm_priority": 1.0,
                                                      "_dagger": True}),
    "relative-dagger-safedagger": ("relative + DAgger with the clone behind the 1 cm safety filter",
                                   {"features": REL, "dagger_rounds": 4, "dagger_safety": 0.01, "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-safedagger": ("relative + DAgger with the clone behind the 1 cm safety filter, "
                                                       "shortest of 4 shortcut paths, LSTM 256",
                                                       {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                        "shortcut": True, "attempts": 4, "dagger_safety": 0.01,
                                                        "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-mix4": ("relative + DAgger, shortest of 4 shortcut paths, LSTM 256, a mixture "
                                                 "head of 4 Gaussians fitted by likelihood",
                                                 {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                  "shortcut": True, "attempts": 4, "components": 4, "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-mix2": ("relative + DAgger, shortest of 4 shortcut paths, LSTM 256, a mixture "
                                                 "head of 2 Gaussians fitted by likelihood",
                                                 {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                  "shortcut": True, "attempts": 4, "components": 2, "_dagger": True}),
    "relative-dagger-shortcut-h256-best4-mix8": ("relative + DAgger, shortest of 4 shortcut paths, LSTM 256, a mixture "
                                                 "head of 8 Gaussians fitted by likelihood",
                                                 {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                  "shortcut": True, "attempts": 4, "components": 8, "_dagger": True}),
    "relative-dagger-shortcut-h256-best8": ("relative + DAgger, shortest of 8 shortcut paths, LSTM 256",
                                            {"features": REL, "hidden": 256, "dagger_rounds": 4, "shortcut": True,
                                             "attempts": 8, "_dagger": True}),
    "relative-dagger-8": ("relative + DAgger, 8 rounds", {"features": REL, "dagger_rounds": 8, "_dagger": True}),
    "relative-dagger-h256": ("relative + DAgger, LSTM 256", {"features": REL, "hidden": 256, "dagger_rounds": 4,
                                                              "_dagger": True}),
}


def arm_range(text: str) -> tuple[int, int]:
    """"2" -> (2, 2); "1-4" -> (1, 4)."""
    lo, _, hi = str(text).partition("-")
    return int(lo), int(hi or lo)


def run(name: str, arms: str, train_tasks: int, test_tasks: int, updates: int, hidden: int, seed: int,
        threads: int, out: Path | None, buffer: int = 500_000, save: Path | None = None,
        per_size: int = 0, safety: float = 0.0, spread_tasks: int = 0, ik_seed_spread: float = 1.0) -> dict:
    import armada
    from armada import _learn
    from armada.bc import BCOptions, train_bc
    desc, changes = RUNS[name]
    changes = dict(changes)
    n_train = int(train_tasks * changes.pop("_tasks", 1.0))
    n_updates = int(updates * changes.pop("_updates", 1.0))
    dagger = changes.pop("_dagger", False)
    opts = BCOptions(**{"hidden": hidden, "updates": n_updates, "threads": threads, "seed": seed, "buffer": buffer,
                        **changes})
    if dagger:
        # The same total budget: a quarter of the updates first, then rounds share the rest.
        opts.updates = n_updates // 2
        opts.dagger_updates = (n_updates - opts.updates) // opts.dagger_rounds
        opts.dagger_tasks = max(100, n_train // opts.dagger_rounds)
    _learn.set_num_threads(threads)
    lo, hi = arm_range(arms)
    train = armada.generate_tasks(n_train, arms=(lo, hi), seed=1000 + seed)
    if spread_tasks > 0:
        train = interleave(train, spread_sampler_tasks(spread_tasks, (lo, hi), 1500 + seed, ik_seed_spread))
    test = armada.generate_tasks(test_tasks, arms=(lo, hi), seed=2000 + seed)
    t0 = time.perf_counter()
    policy, report = train_bc(train, opts, progress=True)
    train_s = time.perf_counter() - t0
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        policy.save(str(save / f"{name}-{arms}arms.armadapl"))
    r = armada.evaluate("policy", test, policy=policy, threads=threads, progress=False)
    rec = r.records
    row = {"run": name, "what": desc, "arms": arms, "train_tasks": n_train, "updates": opts.updates + opts.dagger_rounds *
           opts.dagger_updates, "hidden": opts.hidden, "features": list(opts.features),
           "dagger_rounds": opts.dagger_rounds, "buffer": opts.buffer, "attempts": opts.attempts,
           "arm_priority": opts.arm_priority, "clearance": opts.clearance, "dagger_safety": opts.dagger_safety,
           "components": opts.components, "spread_tasks": spread_tasks,
           "ik_seed_spread": ik_seed_spread if spread_tasks else 0.0,
           "transitions": report["demonstrations"]["transitions"],
           "dagger_demos": sum(d["stored"] for d in report["dagger"]),
           "final_loss": report["loss"][-1][1], "train_seconds": round(train_s, 1), "threads": threads,
           "test_tasks": len(test), "success": r.success_rate(), "collided": float(rec["collided"].mean()),
           "truncated": float(rec["truncated"].mean()), "seed": seed,
           "success_by_arms": {str(n): v["success"] for n, v in r.by_arms().items()} if lo < hi else {}}
    if per_size > 0:
        # The larger per-size check: generate_tasks(per_size, arms=(n, n), seed=2000 + seed) for each size.
        row["per_size_tasks"] = per_size
        row["per_size"] = {}
        for n in range(lo, hi + 1):
            rn = armada.evaluate("policy", armada.generate_tasks(per_size, arms=(n, n), seed=2000 + seed),
                                 policy=policy, threads=threads, progress=False)
            row["per_size"][str(n)] = {"success": rn.success_rate(),
                                       "collided": float(rn.records["collided"].mean())}
            if safety > 0:
                rs = armada.evaluate("policy", armada.generate_tasks(per_size, arms=(n, n), seed=2000 + seed),
                                     policy=policy, threads=threads, progress=False,
                                     spec=armada.PlannerSpec(safety={"clearance": safety}))
                row["per_size"][str(n)].update(safety=safety, success_safety=rs.success_rate(),
                                               collided_safety=float(rs.records["collided"].mean()),
                                               truncated_safety=float(rs.records["truncated"].mean()))
    print(json.dumps(row))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")
    return row


def spread_sampler_tasks(num: int, arms: tuple[int, int], seed: int, spread: float):
    """``num`` static tasks of ``arms`` arms whose IKs start at home + U(-spread, spread) rad per
    joint (``TaskSamplerOptions.ik_seed_spread``): goals on other IK branches than home's."""
    import armada
    options = armada.TaskSamplerOptions()
    options.ik_seed_spread = float(spread)
    return armada.generate_tasks(num, arms=arms, seed=seed, options=options)


def interleave(a, b):
    """The tasks of ``a`` and ``b`` alternated in proportion (b's spread evenly among a's), so that
    every window of DAgger's training tasks holds both kinds."""
    import armada
    both = armada.TaskSet.concatenate([a, b])
    key = np.concatenate([(np.arange(len(a)) + 0.5) / len(a), (np.arange(len(b)) + 0.25) / len(b)])
    return both.select(np.argsort(key, kind="stable"))


def table(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    lines = ["| arms | run | seed | what | demo tasks | first demos (transitions) | buffer | updates | held-out success "
             "| collided | timed out | train s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        by = r.get("success_by_arms") or {}
        what = r["what"] + (" (" + ", ".join(f"{n} arms {v:.2f}" for n, v in by.items()) + ")" if by else "")
        lines.append(f"| {r['arms']} | {r['run']} | {r['seed']} | {what} | {r['train_tasks']} | {r['transitions']} | "
                     f"{r.get('buffer', '')} | {r['updates']} | "
                     f"**{r['success']:.3f}** | {r['collided']:.3f} | {r['truncated']:.3f} | {r['train_seconds']:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", nargs="*", default=[], choices=sorted(RUNS), help="runs to make, in order")
    p.add_argument("--arms", default="2", help='arm count ("2") or mix ("1-4") of the training and held-out tasks')
    p.add_argument("--train-tasks", type=int, default=3000)
    p.add_argument("--test-tasks", type=int, default=300)
    p.add_argument("--updates", type=int, default=8000)
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--buffer", type=int, default=500_000, help="replay buffer capacity (transitions)")
    p.add_argument("--per-size", type=int, default=0,
                   help="also evaluate on this many tasks of each team size (seed 2000 + seed)")
    p.add_argument("--safety", type=float, default=0.0,
                   help="with --per-size, also evaluate each size behind the safety filter of this clearance (m)")
    p.add_argument("--spread-tasks", type=int, default=0,
                   help="also clone on this many tasks whose IKs start away from home (seed 1500 + seed)")
    p.add_argument("--ik-seed-spread", type=float, default=1.0,
                   help="with --spread-tasks: their TaskSamplerOptions.ik_seed_spread (rad)")
    p.add_argument("--save", type=Path, default=None, help="directory to save each run's policy in")
    p.add_argument("--out", type=Path, default=None, help="JSON-lines file to append each run's row to")
    p.add_argument("--table", type=Path, default=None, help="print the rows of this file as markdown and exit")
    p.add_argument("--smoke", action="store_true", help="a tiny run of every code path (seconds)")
    a = p.parse_args(argv)
    if a.table is not None:
        print(table(a.table))
        return
    if a.smoke:
        for name in ("relative", "relative-dagger"):
            run(name, "1-2", 40, 10, 40, 16, a.seed, a.threads, a.out)
        run("relative-dagger-safedagger", "1-2", 40, 10, 40, 16, a.seed, a.threads, a.out, per_size=4, safety=0.01,
            spread_tasks=20)
        return
    if not a.runs:
        p.error("name --runs (or --smoke / --table)")
    for name in a.runs:
        run(name, a.arms, a.train_tasks, a.test_tasks, a.updates, a.hidden, a.seed, a.threads, a.out, a.buffer, a.save,
            a.per_size, a.safety, a.spread_tasks, a.ik_seed_spread)


if __name__ == "__main__":
    main()
