#!/usr/bin/env python3
"""What a build of armada computes, compared with another build's (scripts/check_wheel.sh).

``--write FILE`` records the figures of the armada this interpreter imports (the developer's
build: -march=native); ``--compare FILE`` computes them again with the armada it imports (a
portable wheel's build, in a clean virtual environment) and fails where they differ:

- collision verdicts of 4- and 10-arm teams (native backend) on 3,000 random configurations
  near a free one (about half collide), the colliding arms of 500, and the exact distances of
  300, to 1e-9 m;
- the shipped network's deterministic actions on real 1-, 4- and 10-arm observations, to 1e-5
  (issue 35's bar for other inference paths);
- one env step of fixed actions (its observations to 1e-6), and the shipped planner's actions
  on the same observations, whose filter verdicts must agree.

``--expect-isa LEVEL`` also checks that the build loaded is that x86-64 level's (armada.isa) and
that its module is the wheel's copy for that level.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import armada


def figures() -> dict:
    rng = np.random.default_rng(7)
    out: dict = {}
    for arms, spread in ((4, 0.4), (10, 0.15)):
        # Around a task's free start, so that about half of them collide.
        tasks = armada.generate_tasks(1, arms=(arms, arms), seed=40_000 + arms)
        team = armada.Team(np.asarray(tasks[0].base_poses))
        checker = armada.CollisionChecker(team, "native")
        Q = np.asarray(tasks[0].start) + rng.uniform(-spread, spread, (3000, arms, 6))
        out[f"verdicts_{arms}"] = [bool(checker.in_collision(q)) for q in Q]
        out[f"arm_verdicts_{arms}"] = [np.asarray(checker.colliding_arms(q), bool).tolist() for q in Q[:500]]
        out[f"distances_{arms}"] = [float(checker.min_distance(q)) for q in Q[:300]]
    policy = armada.pretrained_policy()
    policy.set_sampling(0)
    planner = armada.pretrained_planner()
    for arms in (1, 4, 10):
        env = armada.VecEnv(num_envs=8, arms=arms, threads=1)
        obs, _ = env.reset(seed=3)
        actions = np.random.default_rng(arms).uniform(-0.2, 0.2, env.action_space.shape)
        obs, *_ = env.step(actions)
        out[f"observations_{arms}"] = np.asarray(obs["sequence"]).tolist()
        out[f"network_{arms}"] = np.asarray(policy.act(obs)).tolist()
        armada.escape.forget(planner)
        out[f"planner_{arms}"] = np.asarray(planner.act(obs)).tolist()
    return out


def compare(mine: dict, reference: dict) -> list[str]:
    """Where ``mine`` differs from ``reference`` beyond each figure's tolerance."""
    problems = []
    for key, ref in reference.items():
        got = mine[key]
        if "verdicts" in key:
            differ = int(np.sum(np.any(np.asarray(got) != np.asarray(ref), axis=tuple(range(1, np.ndim(ref))))))
            if differ:
                problems.append(f"{key}: {differ} of {len(ref)} verdicts differ")
            continue
        tol = {"distances": 1e-9, "observations": 1e-6, "network": 1e-5, "planner": 1e-5}[key.split("_")[0]]
        err = float(np.max(np.abs(np.asarray(got, float) - np.asarray(ref, float))))
        if not err <= tol:
            problems.append(f"{key}: differs by {err:.3g} (tolerance {tol:g})")
    return problems


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--write", type=Path)
    p.add_argument("--compare", type=Path)
    p.add_argument("--expect-isa")
    a = p.parse_args(argv)
    core = Path(armada._core.__file__)
    print(f"armada {armada.__version__} from {Path(armada.__file__).parent}, core build {armada.isa} ({core.name})")
    if a.expect_isa:
        wheel_copy = core.parent.name == a.expect_isa.replace("-", "_") and core.parent.parent.name == "_isa"
        if armada.isa != a.expect_isa or not wheel_copy:
            print(f"expected the {a.expect_isa} build, got {armada.isa} at {core}")
            return 1
    got = figures()
    if a.write:
        a.write.write_text(json.dumps(got))
        print(f"wrote {a.write}")
    if a.compare:
        problems = compare(got, json.loads(a.compare.read_text()))
        for line in problems:
            print("  " + line)
        if problems:
            return 1
        print(f"  every figure agrees with {a.compare}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
