#!/usr/bin/env python3
"""Table 2 of the paper (static motion planning ablations) at one stated budget per row.

Each row is a training preset (configs/train/): the paper's method and its ablations, each the
paper preset with the one change its section 5.1 describes, and armada's own recipe. Every row
gets the same budget: ``--hours`` of wall time on one thread (``time_limit``, summed over
resumes) and at most ``--env-steps`` env steps of SAC's rollouts (``total_env_steps``). A row's
run is resumable: running the row again continues it (``armada train --resume``), and its small
state (``--export-state``) continues it on another machine.

Then every row's final policy runs on the same held-out tasks, at 2 cm / 0.1 rad, in the env of
its own evaluations (the individualistic row's arms observe themselves alone), and the success
per team size goes to a JSON-lines file beside the paper's numbers.

    python research/table2.py train --row bc --runs runs/table2            # one row's training
    python research/table2.py evaluate --row bc --runs runs/table2 \\
        --tasks data/test-static-1-4.tasks --out docs/results/training/table2.jsonl
    python research/table2.py table docs/results/training/table2.jsonl     # the markdown table

The held-out tasks: the 1-4-arm tasks of the test set (``armada generate-tasks --out
data/test-static --num 3000 --arms 1-10 --seed 30000``; 300 per size).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import armada
from armada.checkpoints import Checkpoints
from armada.train import TrainConfig, train

#: Rows: name -> (training preset, the paper's Table 2 row at 1 / 2 / 3 / 4 arms, or None).
ROWS = {
    "ours": ("paper", (0.988, 0.943, 0.960, 0.951)),
    "no-expert": ("paper-no-expert", (0.001, 0.000, 0.000, 0.000)),
    "bc": ("paper-bc", (0.403, 0.685, 0.645, 0.852)),
    "selfish": ("paper-selfish", (0.139, 0.001, 0.000, 0.000)),
    "individualistic": ("paper-individualistic", (0.224, 0.023, 0.000, 0.000)),
    "armada-fast": ("fast", None),
    # Fig. 8: the fast recipe's clone trained on by SAC with no demonstrations (its partner: armada-fast).
    "fig8-no-expert": ("fast-no-expert", None),
}
#: The paper's names of the rows.
LABELS = {"ours": "Ours (paper preset)", "no-expert": "No expert", "bc": "No RL (BC)", "selfish": "Selfish",
          "individualistic": "Individualistic", "armada-fast": "armada's fast recipe",
          "fig8-no-expert": "Fig. 8: the fast recipe, SAC without demonstrations"}


def budget(hours: float, env_steps: int) -> dict:
    """The options every row shares: the budget and one thread."""
    return {"time_limit": float(hours) * 3600.0, "total_env_steps": int(env_steps), "torch_threads": 1,
            "env_threads": 1}


def train_row(row: str, runs: Path, hours: float, env_steps: int, smoke: dict | None = None) -> dict:
    """Trains (or continues) one row in runs/ROW; returns the run's summary."""
    preset, _ = ROWS[row]
    run = runs / row
    config = TrainConfig.from_yaml(preset).replace(**{**budget(hours, env_steps), **(smoke or {})})
    resume = (run / "checkpoints" / "latest").exists()
    print(f"table2: {'continuing' if resume else 'training'} row {row} ({preset}) in {run}: "
          f"{hours:g} h, {env_steps} env steps", flush=True)
    return train(config, out=run, resume=resume, progress=smoke is None)


def evaluate_row(row: str, runs: Path, tasks, num_envs: int = 16) -> dict:
    """Row ``row``'s final policy on ``tasks`` in its own evaluation env: success per size."""
    run = runs / row
    if not (run / "config.yaml").exists():
        raise FileNotFoundError(f"{run}: no training run (train the row first)")
    config = TrainConfig.from_yaml(run / "config.yaml")
    policy = armada.Policy.load(str(run / "policy.armadapl"))
    ts = armada.TaskSet.load(tasks) if isinstance(tasks, (str, Path)) else tasks
    t0 = time.perf_counter()
    result = run_policy(policy, ts, config.eval_env_config(), num_envs)
    state = json.loads((Checkpoints(run / "checkpoints", config.keep_checkpoints).latest() / "state.json").read_text())
    return {"row": row, "preset": ROWS[row][0], "paper": ROWS[row][1], **result,
            "updates": state["updates"], "bc_steps": state["bc_steps"], "env_steps": state["env_steps"],
            "wall_time_h": state["wall_time"] / 3600.0, "eval_seconds": time.perf_counter() - t0,
            "tasks": int(len(ts)), "budget": {k: config.to_dict()[k] for k in ("time_limit", "total_env_steps")}}


def run_policy(policy, tasks, env_config, num_envs: int) -> dict:
    """Success overall and per team size of ``policy`` (its action mean) on ``tasks``."""
    out = armada.run_episodes(policy, tasks, config=env_config, num_envs=num_envs)
    return {"success": float(np.mean(out["success"])), "success_by_arms": out["success_by_arms"],
            "collided": float(np.mean(out["collided"]))}


def table(path: Path) -> str:
    """The markdown table of a results file (the latest row of each name)."""
    rows = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows[r["row"]] = r
    lines = ["| row | preset | 1 arm | 2 arms | 3 arms | 4 arms | paper (1 / 2 / 3 / 4) | updates | env steps | hours |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ROWS:
        if name not in rows:
            continue
        r = rows[name]
        s = r["success_by_arms"]
        paper = " / ".join(f"{v:.3f}" for v in r["paper"]) if r["paper"] else "-"
        cells = " | ".join(f"{s.get(str(n), s.get(n, float('nan'))):.3f}" for n in (1, 2, 3, 4))
        steps = r["updates"] if r["updates"] else f"{r['bc_steps']} (BC)"
        lines.append(f"| {LABELS[name]} | `{r['preset']}` | {cells} | {paper} | {steps} | {r['env_steps']:,} | "
                     f"{r['wall_time_h']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    tr = sub.add_parser("train", help="train or continue one row")
    tr.add_argument("--row", choices=sorted(ROWS), required=True)
    tr.add_argument("--runs", type=Path, default=Path("runs/table2"))
    tr.add_argument("--hours", type=float, default=2.0, help="wall-clock budget per row (default 2)")
    tr.add_argument("--env-steps", type=int, default=500_000, help="env-step budget per row (default 500,000)")
    ev = sub.add_parser("evaluate", help="one row's final policy on the held-out tasks")
    ev.add_argument("--row", choices=sorted(ROWS), required=True)
    ev.add_argument("--runs", type=Path, default=Path("runs/table2"))
    ev.add_argument("--tasks", required=True, help="held-out task file (300 per size of 1-4 arms)")
    ev.add_argument("--out", type=Path, required=True, help="JSON-lines results file (appended)")
    tb = sub.add_parser("table", help="print the markdown table of a results file")
    tb.add_argument("results", type=Path)
    a = p.parse_args(argv)
    if a.command == "train":
        summary = train_row(a.row, a.runs, a.hours, a.env_steps)
        print(f"table2: row {a.row}: {summary.get('updates', 0)} updates, {summary.get('bc_steps', 0)} cloning steps, "
              f"{summary.get('env_steps', 0)} env steps; held out {summary.get('eval_success', float('nan')):.3f}")
    elif a.command == "evaluate":
        r = evaluate_row(a.row, a.runs, a.tasks)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        with open(a.out, "a") as f:
            f.write(json.dumps(r) + "\n")
        print(f"table2: row {a.row}: success {r['success']:.3f} {r['success_by_arms']} -> {a.out}")
    else:
        print(table(a.results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
