"""A lead for the next way out (a prototype, not shipped): an escaping arm that is held steps
back toward home.

Behind the shipped planner with escaping, standing deadlocks remain where the escape's straight
step is stopped by the filter as the network's was (docs/results/deadlocks.md, "What is left at 4
arms"). This prototype changes one thing in :class:`armada.Escape`: during a spell, an arm whose
last action was held (its joints moved less than 1 mrad since t-1) steps toward the UR5's home
configuration instead, by at most ``--step`` rad per joint, behind the same filter. Each arm
still decides from its own observation. The tasks are research/escape.py's (generate_tasks(N,
arms=(n, n), seed=5000 + n)), so the rows compare with its escape.jsonl rows.

    python research/escape_retreat.py --arms 4 6 8 10 --tasks 200 --step 0.5
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import armada

JOINTS, JOINTS_PREV = armada.envs.OBSERVATION_LAYOUT["joints"], armada.envs.OBSERVATION_LAYOUT["joints_prev"]


class RetreatEscape(armada.Escape):
    """:class:`armada.Escape` whose held escaping arms step toward home (module docstring)."""

    def __init__(self, planner, retreat: float = 0.5, **kwargs):
        super().__init__(planner, **kwargs)
        self.retreat = float(retreat)
        self.home = np.asarray(armada.ArmModel.ur5().home, dtype=float)
        self.retreats = 0

    def apply(self, observation: dict, actions) -> np.ndarray:
        seq = np.asarray(observation["sequence"], np.float32)
        length = np.asarray(observation["length"])
        out = super().apply(observation, actions)
        if seq.ndim != 4:
            return out
        own = armada.envs.own_elements(seq, length).astype(float)
        q = own[..., JOINTS:JOINTS + 6]
        before = own[..., JOINTS_PREV:JOINTS_PREV + 6]
        held = np.abs(q - before).max(-1) < 1e-3
        escaping = np.abs(out - np.asarray(actions, float)).max(-1) > 1e-9
        back = escaping & held & (length > 0)
        if back.any():
            d = (self.home - q + np.pi) % (2 * np.pi) - np.pi
            step = d / np.maximum(np.abs(d).max(-1, keepdims=True) / self.retreat, 1.0)
            out[back] = step[back]
            self.retreats += int(back.sum())
        return out


def run(arms: int, tasks: int, retreat: float) -> dict:
    """One row: the shipped planner with the retreating escape on the size's tasks."""
    ts = armada.generate_tasks(tasks, arms=(arms, arms), seed=5000 + arms)
    spec = armada.pretrained_spec()
    policy = armada.pretrained_policy()
    policy.set_sampling(spec.temperature, 0)
    escape = RetreatEscape(armada.Homing(policy, spec.homing), retreat, window=spec.escape,
                           progress=spec.escape_progress, steps=spec.escape_steps, step=spec.escape_step)
    planner = armada.Shielded(escape, spec.safety_filter())
    t = time.perf_counter()
    r = armada.run_episodes(planner, ts, num_envs=16)
    return {"arms": arms, "tasks": tasks, "retreat": retreat, "success": float(r["success"].mean()),
            "collided": float(r["collided"].mean()), "truncated": float(r["truncated"].mean()),
            "retreats": escape.retreats, "seconds": round(time.perf_counter() - t, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", type=int, nargs="+", default=[4, 6, 8, 10])
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--step", type=float, default=0.5, help="largest joint step (rad) of the retreat")
    p.add_argument("--out", default=None, help="JSON lines file to append the rows to")
    a = p.parse_args(argv)
    for n in a.arms:
        row = run(n, a.tasks, a.step)
        print(json.dumps(row), flush=True)
        if a.out:
            with open(a.out, "a") as f:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
