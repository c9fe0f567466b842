#!/usr/bin/env python3
"""The cost of a portable build (issue 35, item 5): the shipped network, the full planner, the
env step and the collision checker, timed on one thread for extension builds of different
instruction sets, in turn.

The project builds with -march=native by default (CMake ARMADA_NATIVE_ARCH). Build the variants
to compare first, each in its own directory, for example x86-64-v3 (AVX2 and FMA) and the plain
x86-64 baseline (SSE2):

    cmake -S . -B build/isa-v3 -G Ninja -DCMAKE_BUILD_TYPE=Release -DARMADA_BUILD_PYTHON=ON \\
        -DARMADA_NATIVE_ARCH=OFF -DCMAKE_CXX_FLAGS=-march=x86-64-v3 \\
        -DPython_EXECUTABLE=$PWD/.venv/bin/python -Dpybind11_DIR=$(.venv/bin/python -m pybind11 --cmakedir)
    cmake --build build/isa-v3 -j2
    python bench/bench_isa.py --builds native=build/cp311-cp311-linux_x86_64 v3=build/isa-v3 \\
        --out bench/results/isa.json
    python bench/bench_isa.py --smoke     # the installed build alone, tiny: proves the script runs

The portable wheel's builds (scripts/check_wheel.sh builds them in build/wheel) compare the same
way: ``--builds native=build/cp311-cp311-linux_x86_64 v4=build/wheel/isa/x86_64_v4
v3=build/wheel/isa/x86_64_v3 x86-64=build/wheel/isa/x86_64``.

Each round runs every build in a process of its own, whose ``armada`` package is the project's
Python sources beside that build's extension modules. The machine's speed drifts, so the rounds
interleave the builds and each figure is the best of its rounds; the ratios are each build's
over the first one's (time: above 1 is slower; rates: below 1 is slower). numpy's SGEMM, which
picks its kernels at run time, is timed beside them as a check on the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RATES = ("sgemm_gflops", "env_arm_steps_per_s")


def worker(smoke: bool) -> dict:
    """The figures of the build this process imports (times in µs per arm and step)."""
    import time

    import numpy as np

    import armada
    from bench_inference import closed_loop

    def best(fn, rounds, number):
        t = np.inf
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            t = min(t, (time.perf_counter() - t0) / number)
        return t

    rounds, number, envs, steps = (1, 2, 2, 3) if smoke else (5, 20, 16, 60)
    a = np.random.default_rng(0).standard_normal((1024, 1024), dtype=np.float32)
    c = np.empty_like(a)
    out = {"core": armada._core.__file__, "sgemm_gflops": 2 * 1024 ** 3 / best(lambda: np.matmul(a, a, out=c), 3, 5) / 1e9}
    policy, planner = armada.pretrained_policy(), armada.pretrained_planner()
    for arms in ((2,) if smoke else (4, 10)):
        env = armada.VecEnv(num_envs=envs, arms=arms, threads=1)
        obs, _ = env.reset(seed=1)
        obs, *_ = env.step(np.random.default_rng(0).uniform(-0.3, 0.3, env.action_space.shape))
        out[f"network_us_{arms}"] = 1e6 * best(lambda: policy.act(obs), rounds, number) / float((obs["length"] > 0).sum())
        # The planner on the observations of its own closed loop, replayed (bench_inference's rows).
        row = closed_loop(planner, policy, [arms], envs, steps, max(1, rounds // 2))[0]
        out[f"planner_us_{arms}"] = row["planner_us_per_arm_step"]
        env = armada.VecEnv(num_envs=envs, arms=arms, threads=1)
        env.reset(seed=2)
        small = np.random.default_rng(1).uniform(-0.05, 0.05, env.action_space.shape)
        out[f"env_arm_steps_per_s_{arms}"] = envs * arms / best(lambda: env.step(small), rounds, number)
        # The collision checker alone: verdicts of configurations near a task's free start
        # (about half of them collide), one query each.
        task = armada.generate_tasks(1, arms=(arms, arms), seed=40_000 + arms)[0]
        checker = armada.CollisionChecker(armada.Team(np.asarray(task.base_poses)), "native")
        Q = np.asarray(task.start) + np.random.default_rng(2).uniform(-0.3, 0.3, (50 if smoke else 500, arms, 6))
        out[f"collision_us_{arms}"] = 1e6 * best(lambda: [checker.in_collision(q) for q in Q], rounds, 1) / len(Q)
    return out


def package_for(build: Path, into: Path) -> Path:
    """A directory whose ``armada`` is the project's sources with ``build``'s extension modules."""
    import armada
    pkg = into / "armada"
    shutil.copytree(ROOT / "python" / "armada", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    # The data the install puts beside the extension modules (the editable install's sources lack it).
    places = (Path(armada.__file__).parent, Path(armada._core.__file__).parent)
    configs = next((w / "configs" for w in places if (w / "configs").is_dir()), None)
    if configs is not None:
        shutil.copytree(configs, pkg / "configs")
    modules = sorted(build.glob("_core*.so")) + sorted(build.glob("_learn*.so"))
    if not any(m.name.startswith("_core") for m in modules):
        raise SystemExit(f"{build} holds no _core extension module: build it first (see --help)")
    for m in modules:
        shutil.copy2(m, pkg / m.name)
    return into


def run_worker(path: Path | None, smoke: bool) -> dict:
    """The worker's figures in a fresh process, importing armada from ``path`` (None: installed)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    args = [sys.executable, __file__, "--worker"] + (["--smoke"] if smoke else [])
    if path is not None:
        env["ARMADA_BENCH_PACKAGE"] = str(path)
    done = subprocess.run(args, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"the worker for {path or 'the installed build'} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--builds", nargs="*", default=[], metavar="NAME=DIR",
                   help="extension build directories to compare, the first the reference")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--out", default=None)
    p.add_argument("--smoke", action="store_true", help="the installed build, one tiny round")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.smoke)))
        return 0
    builds = [b.split("=", 1) for b in a.builds]
    if any(len(b) != 2 for b in builds):
        p.error("expected --builds NAME=DIR ...")
    if not builds and not a.smoke:
        p.error("give at least one --builds NAME=DIR (or --smoke)")
    with tempfile.TemporaryDirectory() as tmp:
        paths = {name: package_for(Path(d), Path(tmp) / name) for name, d in builds} or {"installed": None}
        best: dict = {}
        for r in range(1 if a.smoke else a.rounds):
            for name, path in paths.items():
                got = run_worker(path, a.smoke)
                print(f"round {r + 1}, {name}: " + ", ".join(f"{k} {v:.1f}" for k, v in got.items() if k != "core"),
                      flush=True)
                mine = best.setdefault(name, {})
                for k, v in got.items():
                    if k == "core":
                        mine[k] = v
                    else:
                        pick = max if k.startswith(RATES) else min
                        mine[k] = pick(mine.get(k, v), v)
    first = next(iter(best))
    ratios = {name: {k: v / best[first][k] for k, v in fig.items() if k != "core"} for name, fig in best.items()}
    for name in best:
        print(f"{name} over {first}: " + ", ".join(f"{k} {v:.3f}" for k, v in ratios[name].items()))
    if a.out:
        from bench_results import machine, write_json
        write_json(a.out, {"machine": machine(), "threads": 1, "builds": dict(builds), "best": best,
                           "ratios_over_first": ratios, "smoke": a.smoke})
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    if os.environ.get("ARMADA_BENCH_PACKAGE") and "--worker" in sys.argv:
        # This build's package first, ahead of the editable install's finder.
        sys.path.insert(0, os.environ["ARMADA_BENCH_PACKAGE"])
        sys.meta_path[:] = [f for f in sys.meta_path if not type(f).__module__.startswith("_editable")]
    sys.exit(main())
