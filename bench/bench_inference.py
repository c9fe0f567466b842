#!/usr/bin/env python3
"""The shipped network's decision rate against the core's peak, on one thread: the shipped policy
(LSTM 256, mixture head; ``Policy.act``, sampling as shipped) on 16 envs of 4 and of 10 arms,
in GFLOP/s of its own arithmetic, beside a large float32 matrix product (numpy's SGEMM) on the
same core in the same run. The goal (issue 31): the network at >= 60% of the SGEMM rate.

FLOPs of a decision: per arm and sequence element, 2 I 4H for the LSTM's input product and,
past the first element, 2 H 4H for its recurrent one (I the input with its features, H the
hidden size); per arm, 2 sum(in x out) for the MLP head.
Beside it, the full planner as shipped (``pretrained_planner()``: the network, homing and the
team safety filter), per arm, and its ratio to the network (goal: <= 2x).

The observations are those of a real step (each arm's sequence holds its neighbours within
1.7 m), so the sequence lengths are the env's. The ``closed_loop`` rows time both on the
observations of a closed-loop run of the planner instead (see :func:`closed_loop`).

Usage: python bench/bench_inference.py --out bench/results/inference.json [--smoke]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads its BLAS: one thread, as the policy runs

import argparse  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

import armada  # noqa: E402

from bench_results import best_of, machine, write_json  # noqa: E402


def sgemm_gflops(n: int, repeats: int) -> float:
    """numpy's float32 matrix product of two n x n matrices, GFLOP/s."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n), dtype=np.float32)
    b = rng.standard_normal((n, n), dtype=np.float32)
    out = np.empty((n, n), np.float32)
    t = best_of(lambda: np.matmul(a, b, out=out), repeats, 1)
    return 2.0 * n ** 3 / t / 1e9


def decision_flops(policy, length: np.ndarray) -> float:
    """The arithmetic of one forward pass over arms of these sequence lengths."""
    arrays = policy.arrays()
    four_h, inputs = arrays["lstm.weight_ih_l0"].shape
    hidden = arrays["lstm.weight_hh_l0"].shape[1]
    mlp = sum(w.shape[0] * w.shape[1] for k, w in arrays.items() if k.startswith("mlp.") and k.endswith(".weight"))
    steps, arms = float(length[length > 0].sum()), float((length > 0).sum())
    # The first element of a sequence has no recurrent product (the state starts at zero).
    return 2.0 * four_h * (inputs * steps + hidden * (steps - arms)) + 2.0 * mlp * arms


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="bench/results/inference.json")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--smoke", action="store_true", help="tiny run that only proves the script works")
    armada.PlannerSpec.add_arguments(p)  # the full planner: the shipped spec, changed by these flags
    a = p.parse_args(argv)
    spec = armada.PlannerSpec.from_arguments(a, base=armada.pretrained_spec()) or armada.pretrained_spec()
    repeats, number, rounds = (1, 2, 1) if a.smoke else (5, 20, 3)
    n = 256 if a.smoke else 2048
    policy = armada.pretrained_policy()
    planner = armada.pretrained_planner(spec=spec)  # network + homing + filter, as shipped by default
    cases = []
    for arms in ([2] if a.smoke else [1, 4, 10]):
        env = armada.VecEnv(num_envs=a.envs, arms=arms, threads=1)
        obs, _ = env.reset(seed=1)
        obs, *_ = env.step(np.random.default_rng(0).uniform(-0.3, 0.3, env.action_space.shape))
        cases.append((arms, obs))
    # Rounds of SGEMM and every case in turn, each rate the best of its rounds: a machine whose
    # speed drifts (a shared or throttled core) moves both alike.
    peak, times = 0.0, {}
    for _ in range(rounds):
        peak = max(peak, sgemm_gflops(n, repeats))
        for arms, obs in cases:
            t = best_of(lambda: policy.act(obs), repeats, number)
            times[arms] = min(times.get(arms, t), t)
            # The same observation again and again reads to the planner's escaping as arms that
            # never progress: it forgets them first, so that no spell starts within a round.
            armada.escape.forget(planner)
            t = best_of(lambda: planner.act(obs), repeats, max(1, number // 4))
            times[-arms] = min(times.get(-arms, t), t)
    print(f"numpy SGEMM (one thread): {peak:.1f} GFLOP/s", flush=True)
    rows = []
    for arms, obs in cases:
        length, t = obs["length"], times[arms]
        gflops = decision_flops(policy, length) / t / 1e9
        active = float((length > 0).sum())
        row = {"arms": arms, "envs": a.envs, "mean_sequence_length": float(length[length > 0].mean()),
               "us_per_arm": 1e6 * t / active, "gflops": gflops, "share_of_sgemm": gflops / peak,
               "planner_us_per_arm": 1e6 * times[-arms] / active, "planner_over_network": times[-arms] / t}
        rows.append(row)
        print(f"  {arms:2d} arms x {a.envs} envs: {row['us_per_arm']:7.1f} us/arm, {gflops:5.1f} GFLOP/s "
              f"= {100 * row['share_of_sgemm']:.0f}% of SGEMM (mean sequence {row['mean_sequence_length']:.1f}); "
              f"the full planner {row['planner_us_per_arm']:.1f} us/arm = {row['planner_over_network']:.1f}x the network",
              flush=True)
    loops = closed_loop(planner, policy, [2] if a.smoke else [4, 10], a.envs, 8 if a.smoke else 120,
                        1 if a.smoke else 3)
    result = {"machine": machine(), "threads": 1, "sgemm_gflops": peak, "policy": "shipped ur5 (LSTM 256, mixture head)",
              "goal": ">= 60% of the same-run SGEMM rate at 4 and 10 arms; the planner <= 2x the network (issue 31)",
              "spec": spec.to_dict(), "rows": rows, "closed_loop": loops, "smoke": a.smoke}
    write_json(a.out, result)
    print(f"wrote {a.out}")
    return 0


def closed_loop(planner, policy, arm_counts, envs: int, steps: int, replays: int) -> list[dict]:
    """The planner and the network on the observations of a closed loop: the shipped planner runs
    ``steps`` steps of ``envs`` generated tasks through the env; its observations are kept and
    replayed in order, ``replays`` times, to the planner (its memory forgotten before each replay)
    and to the network, each the best of its replays. Unlike the repeated observation above, the
    arms here move as the planner moves them: fewer of them yield or slide than after one random
    step, and the escaping watches real progress. Where the planner has a team filter, the
    filter alone is timed too, on the actions the planner inside it proposes for the same
    observations."""
    import time
    rows = []
    for arms in arm_counts:
        tasks = armada.generate_tasks(envs, arms=(arms, arms), seed=31_000 + arms)
        env = armada.VecEnv(num_envs=envs, tasks=tasks, arms=arms, threads=1, task_order="sequential")
        obs, _ = env.reset(seed=1)
        armada.escape.forget(planner)
        record = []
        for _ in range(steps):
            record.append({k: v.copy() for k, v in obs.items()})
            obs, *_ = env.step(planner.act(obs))
        active = float(sum((o["length"] > 0).sum() for o in record))
        # The team filter alone, on the actions its planner proposes for the recorded observations.
        shield = planner
        while shield is not None and not hasattr(shield, "safety"):
            shield = getattr(shield, "planner", None)
        proposals = []
        if shield is not None:
            armada.escape.forget(planner)
            proposals = [np.asarray(shield.planner.act(o)) for o in record]
        best = {}
        for _ in range(replays):
            for name, fn in (("planner", planner.act), ("network", policy.act)):
                armada.escape.forget(planner)
                t0 = time.perf_counter()
                for o in record:
                    fn(o)
                best[name] = min(best.get(name, np.inf), time.perf_counter() - t0)
            if proposals:
                t0 = time.perf_counter()
                for o, proposed in zip(record, proposals):
                    shield.safety.filter(o, proposed)
                best["filter"] = min(best.get("filter", np.inf), time.perf_counter() - t0)
        row = {"arms": arms, "envs": envs, "steps": steps, "network_us_per_arm_step": 1e6 * best["network"] / active,
               "planner_us_per_arm_step": 1e6 * best["planner"] / active,
               "planner_over_network": best["planner"] / best["network"],
               "filter_us_per_arm_step": 1e6 * best["filter"] / active if proposals else None}
        rows.append(row)
        alone = f", the filter alone {row['filter_us_per_arm_step']:.1f}" if proposals else ""
        print(f"  closed loop, {arms:2d} arms x {envs} envs, {steps} steps: "
              f"the network {row['network_us_per_arm_step']:.1f} us/arm-step, "
              f"the planner {row['planner_us_per_arm_step']:.1f} = {row['planner_over_network']:.1f}x{alone}",
              flush=True)
    return rows


if __name__ == "__main__":
    sys.exit(main())
