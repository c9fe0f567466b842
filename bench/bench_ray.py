"""Scaling of the chunked batch jobs and of training rollouts on Ray (armada.distributed,
armada.rollouts) against the local loop, on this machine: chunks per second of plan-experts and of
evaluate (the Jacobian baseline), and env steps per second of training rollouts (the fast preset's
envs, rounds and expert demonstrations on failure, acting with the shipped ``ur5`` policy), with
the local path and with Ray clusters of 1 and 2 one-CPU workers, and Ray's own cost per chunk (a
chunk that does nothing). From these it projects a cluster.

Ray binds the machine's address, so the benchmark re-runs itself in network and PID namespaces
of its own (``unshare``; root) where only loopback exists.

    python bench/bench_ray.py --out bench/results/ray.json
    python bench/bench_ray.py --smoke
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time


def _noop(k: int) -> int:
    return k


def _warm(k: int) -> int:
    """A worker's first task: imports armada and builds its caches (collision bounds)."""
    import armada
    armada.plan_experts(armada.generate_tasks(2, arms=(2, 2), seed=k, threads=1), threads=1)
    return k


def _measure(label: str, fn, jobs, shared, ray_address, num_cpus: float = 1) -> dict:
    from armada.distributed import run_chunks
    got = []
    t0 = time.perf_counter()
    run_chunks(fn, jobs, lambda i, r: got.append(i), ray_address=ray_address, num_cpus=num_cpus, shared=shared)
    dt = time.perf_counter() - t0
    assert len(got) == len(jobs)
    return {"job": label, "chunks": len(jobs), "seconds": round(dt, 3), "chunks_per_s": len(jobs) / dt}


def _rollouts(where: str, workers, rounds: int) -> dict:
    """Env steps per second of training rollouts: ``rounds`` rounds of the fast preset's rollout
    group, locally (one worker in this process) or on ``workers`` Ray actors (pipelined as in
    training; the learner's updates are left out, so this is the rollouts' own rate)."""
    import armada
    from armada.rollouts import RayRollouts, RolloutWorker
    from armada.train import TrainConfig
    cfg = TrainConfig.from_yaml("fast")
    policy = armada.pretrained_policy("ur5")
    arrays = policy.arrays()
    got = {"env_steps": 0, "transitions": 0, "demonstrations": 0, "bytes": 0}

    def tally(results):
        for r in results:
            got["env_steps"] += r["env_steps"]
            got["transitions"] += len(r["length"])
            got["demonstrations"] += sum(len(d["keys"]) for d in r["demonstrations"])
            got["bytes"] += sum(r[k].nbytes for k in ("obs", "next_obs", "length", "next_length", "actions",
                                                       "rewards", "terminal"))
    if workers is None:
        worker = RolloutWorker(cfg, 0, 1)
        worker.collect(cfg.env_steps_per_round, policy=policy)  # warm: caches, first planning
        t0 = time.perf_counter()
        for _ in range(rounds):
            tally([worker.collect(cfg.env_steps_per_round, policy=policy)])
    else:
        group = RayRollouts(cfg, workers, "", 1, [])
        group.collect(cfg.env_steps_per_round, arrays_fn=lambda: arrays)  # warm (and launches a round)
        t0 = time.perf_counter()
        for _ in range(rounds):
            tally(group.collect(cfg.env_steps_per_round, arrays_fn=lambda: arrays))
        group.close()
    dt = time.perf_counter() - t0
    return {"job": "training rollouts", "where": where, "rounds": rounds, "seconds": round(dt, 3),
            "env_steps_per_s": got["env_steps"] / dt, "transitions_per_s": got["transitions"] / dt,
            "demonstrations_per_s": got["demonstrations"] / dt, "mb_per_round": got["bytes"] / rounds / 1e6}


def _training(where: str, workers, updates: int, tmp: str, warmup: int = 2000) -> dict:
    """A real training run's rates: the fast preset's SAC loop (its envs, rounds, batch and
    network; no warm start, so the policy starts untrained and fails often, as a run from scratch
    does) for ``updates`` updates, the rollouts local or on ``workers`` Ray actors."""
    from armada.train import TrainConfig, Trainer
    cfg = TrainConfig.from_yaml("fast").replace(
        prefill_demonstrations=0, bc_updates=0, bc_dagger_rounds=0, critic_warmup_updates=0, warmup=warmup,
        total_updates=updates, eval_every=0, eval_tasks=0, checkpoint_every=10**6, torch_threads=1,
        demo_buffer=200_000)
    out = os.path.join(tmp, where.replace(" ", "_").replace(",", ""))
    t = Trainer(cfg, out, progress=False, ray_address=None if workers is None else "", workers=workers or 1)
    s = t.run()
    wall = s["wall_time"]
    prof = s["profile"]
    return {"job": "training (fast preset's SAC loop)", "where": where, "updates": s["updates"],
            "seconds": round(wall, 2), "env_steps_per_s": s["env_steps"] / wall, "updates_per_s": s["updates"] / wall,
            "update_share": prof["updates"]["share"], "rollout_wait_share": prof["rollouts"]["share"]}


def run(a) -> dict:
    import ray

    import armada
    from armada.expert import plan_range
    from armada.evaluate import remote_chunk
    n = a.chunks * a.chunk
    tasks = armada.generate_tasks(n, arms=(1, 4), seed=7, threads=1)
    plan_jobs = [(k * a.chunk, (k + 1) * a.chunk, {"threads": 1, "shortcut": True}) for k in range(a.chunks)]
    import numpy as np
    eval_jobs = [(np.arange(k * a.chunk, (k + 1) * a.chunk), 1, 16, k * a.chunk) for k in range(a.chunks)]
    rows = []
    # What the driver does per chunk on any cluster: write the chunk's file.
    import tempfile
    chunk = plan_range(tasks, 0, a.chunk, {"threads": 1, "shortcut": True})
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        for k in range(5):
            chunk.save(os.path.join(d, f"chunk_{k}.experts"))
        write_s = (time.perf_counter() - t0) / 5
    rows.append({"job": "driver writes one plan-experts chunk", "where": "driver", "tasks_per_chunk": a.chunk,
                 "seconds_per_chunk": write_s})
    print(f"{'driver':18s} {'write a chunk':20s} {1e3 * write_s:8.2f} ms per chunk ({a.chunk} tasks)", flush=True)
    for workers in [None, *a.workers]:
        where = "local" if workers is None else f"ray, {workers} worker{'s' * (workers > 1)}"
        address = None
        if workers is not None:
            ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
            address = ""
            # Warm the workers: their first task imports armada and builds its caches.
            _measure("warm", _warm, [(k,) for k in range(4 * workers)], [], address)
        for label, fn, jobs, shared in (
                ("plan-experts", plan_range, plan_jobs, [(0, tasks)]),
                ("evaluate (baseline)", remote_chunk, eval_jobs,
                 [(0, "baseline"), (1, None), (2, tasks), (3, 0), (4, None)])):
            row = _measure(label, fn, jobs, shared, address)
            row.update(where=where, tasks_per_chunk=a.chunk)
            rows.append(row)
            print(f"{where:18s} {label:20s} {row['chunks_per_s']:8.2f} chunks/s ({a.chunk} tasks each)", flush=True)
        row = _rollouts(where, workers, a.rounds)
        rows.append(row)
        print(f"{where:18s} {'training rollouts':20s} {row['env_steps_per_s']:8.0f} env steps/s "
              f"({row['demonstrations_per_s']:.1f} demonstrations/s, {row['mb_per_round']:.2f} MB per round)",
              flush=True)
        with tempfile.TemporaryDirectory() as d:
            row = _training(where, workers, a.updates, d, warmup=a.warmup)
        rows.append(row)
        print(f"{where:18s} {'training':20s} {row['env_steps_per_s']:8.0f} env steps/s, "
              f"{row['updates_per_s']:.2f} updates/s (updates {row['update_share']:.0%} of the wall time, "
              f"waiting on workers {row['rollout_wait_share']:.0%})", flush=True)
        if workers is not None:
            row = _measure("empty chunk", _noop, [(k,) for k in range(a.overhead_chunks)], [], address)
            row.update(where=where, seconds_per_chunk=row["seconds"] / row["chunks"])
            rows.append(row)
            print(f"{where:18s} {'empty chunk':20s} {1e3 * row['seconds_per_chunk']:8.2f} ms per chunk", flush=True)
            ray.shutdown()
    return {"benchmark": "Ray batch jobs", "machine": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "ray": ray.__version__, "rows": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--chunks", type=int, default=16)
    p.add_argument("--chunk", type=int, default=250, help="tasks per chunk")
    p.add_argument("--overhead-chunks", type=int, default=200)
    p.add_argument("--rounds", type=int, default=300, help="training rollout rounds")
    p.add_argument("--updates", type=int, default=300, help="updates of the training measurement")
    p.add_argument("--warmup", type=int, default=2000, help="env steps before the training measurement's updates")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="Ray worker counts to measure")
    p.add_argument("--out", default=None)
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--in-namespace", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.smoke:
        # Two workers run every code path one worker does; one Ray start is the smoke run's main cost.
        a.chunks, a.chunk, a.overhead_chunks, a.rounds, a.updates, a.workers, a.warmup = 2, 5, 4, 3, 3, [2], 200
    if not a.in_namespace:
        cmd = ["unshare", "--net", "--pid", "--mount-proc", "--fork", "bash", "-c",
               "ip link set lo up && exec \"$0\" \"$@\"", sys.executable, os.path.abspath(__file__), "--in-namespace",
               *(argv if argv is not None else sys.argv[1:])]
        return subprocess.run(cmd).returncode
    result = run(a)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
