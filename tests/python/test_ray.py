"""Chunked batch jobs on Ray (armada.distributed, ``--ray``): the same output as the local run, a
killed worker loses no chunk, and a real two-node cluster (``ray start --head`` and a second
``ray start --address``) runs plan-experts and training.

Every test runs Ray inside namespaces of its own (``unshare --net --pid --mount-proc --fork``):
only loopback exists there, so Ray cannot bind the machine's address, and when the namespace's
first process exits the kernel ends every process Ray started in it."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("ray", reason="Ray is not installed: pip install \"armada[ray]\" to run the cluster tests")

import armada  # noqa: E402
from armada import cli  # noqa: E402

UNSHARE = ["unshare", "--net", "--pid", "--mount-proc", "--fork"]


def _namespaces_work() -> bool:
    try:
        return subprocess.run(UNSHARE + ["true"], capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


pytestmark = pytest.mark.skipif(not _namespaces_work(),
                                reason="needs unshare (root) for network and PID namespaces: Ray must see loopback only")


def in_namespace(shell: str, cwd, timeout: int = 300) -> subprocess.CompletedProcess:
    """Runs a shell command line in fresh network and PID namespaces with loopback up."""
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""),
               RAY_USAGE_STATS_ENABLED="0")
    r = subprocess.run(UNSHARE + ["bash", "-c", f"set -e; ip link set lo up; {shell}"], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"exit {r.returncode}\nstdout:\n{r.stdout[-4000:]}\nstderr:\n{r.stderr[-4000:]}"
    return r


def python(script: str) -> str:
    return f"{shlex.quote(sys.executable)} -c {shlex.quote(textwrap.dedent(script))}"


def same_experts(a: armada.ExpertSet, b: armada.ExpertSet) -> None:
    """Equal demonstrations: every field but the planning times, and every path."""
    assert len(a) == len(b)
    for name in armada.expert._FIELDS:
        if name != "seconds":
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for i in range(len(a)):
        np.testing.assert_array_equal(a.path(i), b.path(i))
        np.testing.assert_array_equal(a.actions(i), b.actions(i))


def test_batch_jobs_on_ray_match_the_local_run(tmp_path):
    gen = ["generate-tasks", "--num", "60", "--chunk", "20", "--seed", "3", "--arms", "1-3", "--threads", "1"]
    plan = ["plan-experts", "--chunk", "20", "--threads", "1"]
    ev = ["evaluate", "--planner", "baseline", "--chunk", "20", "--threads", "1", "--quiet"]
    # One process runs the four jobs on one Ray instance (each `armada` run would start its own).
    jobs = [gen + ["--out", "ray-tasks", "--ray"],
            plan + ["--tasks", "ray-tasks", "--out", "ray-experts", "--ray"],
            ev + ["--tasks", "ray-tasks", "--out", "ray-eval", "--ray"],
            ev + ["--tasks", "ray-tasks", "--out", "ray-eval-safe", "--safety-clearance", "0.01", "--safety-reach",
                  "0.43", "--safety-lead", "2", "--safety-resolution", "0.05", "--safety-yield-step", "1",
                  "--safety-slide", "0.5", "--ray"]]
    r = in_namespace(python(f"""
        import ray
        from armada import cli
        for argv in {jobs!r}:
            assert cli.main(argv) == 0, argv
        ray.shutdown()
    """), tmp_path)
    assert "generate-tasks (ray)" in r.stderr, "the bar says the chunks run on Ray"
    assert cli.main(gen + ["--out", str(tmp_path / "tasks")]) == 0
    for k in range(3):
        assert (tmp_path / f"ray-tasks/chunk_{k:06d}.tasks").read_bytes() == \
            (tmp_path / f"tasks/chunk_{k:06d}.tasks").read_bytes()
    assert cli.main(plan + ["--tasks", str(tmp_path / "tasks"), "--out", str(tmp_path / "experts")]) == 0
    same_experts(armada.ExpertSet.load(str(tmp_path / "ray-experts")), armada.ExpertSet.load(str(tmp_path / "experts")))
    local = armada.evaluate("baseline", str(tmp_path / "tasks"), chunk=20, threads=1, progress=False)
    remote = armada.EvaluationResult.load(str(tmp_path / "ray-eval"))
    for name in ("success", "collided", "truncated", "steps"):
        np.testing.assert_array_equal(remote.records[name], local.records[name], err_msg=name)
    # The planner spec travels to the workers whole, the filter with all its options.
    spec = armada.PlannerSpec(safety={"clearance": 0.01, "reach": 0.43, "lead": 2, "resolution": 0.05,
                                      "yield_step": 1.0, "slide": 0.5})
    local = armada.evaluate("baseline", str(tmp_path / "tasks"), chunk=20, threads=1, progress=False, spec=spec)
    remote = armada.EvaluationResult.load(str(tmp_path / "ray-eval-safe"))
    assert "safety filter (1 cm, reach 0.43, lead 2, resolution 0.05, yield_step 1, slide 0.5)" in remote.label
    assert remote.meta["spec"] == spec.to_dict()
    for name in ("success", "collided", "truncated", "steps"):
        np.testing.assert_array_equal(remote.records[name], local.records[name], err_msg=name)


def test_a_killed_worker_loses_no_chunk(tmp_path):
    """The first attempt of every chunk kills its own worker (kill -9); Ray runs it again."""
    in_namespace(python(f"""
        import os, signal, armada
        from armada import distributed
        def chunk(k):
            marker = os.path.join({str(tmp_path)!r}, f"killed-{{k}}")
            if not os.path.exists(marker):
                open(marker, "w").close()
                os.kill(os.getpid(), signal.SIGKILL)
            return armada.generate_tasks(10, arms=(1, 3), seed=5, threads=1, first=10 * k)
        got = {{}}
        distributed.run_chunks(chunk, [(k,) for k in range(3)], got.__setitem__, ray_address="")
        for k, ts in got.items():
            ts.save(os.path.join({str(tmp_path)!r}, f"chunk-{{k}}.tasks"))
        import ray
        ray.shutdown()
    """), tmp_path)
    for k in range(3):
        assert (tmp_path / f"killed-{k}").exists(), "every chunk's first worker was killed"
        got = armada.TaskSet.load(str(tmp_path / f"chunk-{k}.tasks"))
        want = armada.generate_tasks(10, arms=(1, 3), seed=5, threads=1, first=10 * k)
        np.testing.assert_array_equal(got.start, want.start)
        np.testing.assert_array_equal(got.base_poses, want.base_poses)


# A training run of every phase in seconds, for the rollout workers' tests.
TINY_TRAIN = dict(arms=[1, 2], num_envs=4, hidden=16, actor_widths=[16, 12], critic_widths=[16], batch=32,
                  replay=5000, warmup=200, demo_buffer=5000, prefill_demonstrations=20, bc_updates=20,
                  critic_warmup_updates=3, total_updates=60, log_every=5, checkpoint_every=20, eval_every=30,
                  eval_tasks=8, torch_threads=1, expert_from="both", bc_lr=1e-3, expert_batch=4, bc_dagger_rounds=0)


def _tiny_config(tmp_path, **changes):
    import yaml
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY_TRAIN, **changes}))
    return path


def _checkpoint_state(run):
    import json
    name = (run / "checkpoints" / "latest").read_text().strip()
    return json.loads((run / "checkpoints" / name / "state.json").read_text())


def test_training_rollouts_on_ray_workers_then_a_resume(tmp_path):
    from armada.train import load_log
    _tiny_config(tmp_path)
    r = in_namespace(" && ".join([
        "armada train --config tiny.yaml --out run --ray --workers 2 --quiet",
        "armada train --out run --resume --set total_updates=80 --ray --workers 1 --quiet",
    ]), tmp_path)
    assert "2 rollout worker(s) on 1 Ray node(s), 0 replaced" in r.stdout
    assert "80 updates" in r.stdout and "1 rollout worker(s)" in r.stdout
    run = tmp_path / "run"
    state = _checkpoint_state(run)
    # Every worker's stream and queues are in the checkpoint; both gave transitions and failures.
    assert len(state["workers"]) == 2 and all(w["rng"] is not None for w in state["workers"])
    assert state["updates"] == 80 and state["resumes"] == 1 and state["expert_stored"] > 0
    assert state["worker_profile"]["env"] > 0 and state["profile"]["rollouts"] > 0
    log = load_log(run)
    sac = log["phase"] == "sac"
    assert np.all(np.diff(log["updates"][sac]) > 0) and log["updates"][sac].max() == 80
    assert np.isfinite(log["eval_success"][sac]).sum() >= 2
    armada.Policy.load(str(run / "policy.armadapl"))
    # Two workers give a round twice the local loop's env steps.
    assert cli.main(["train", "--config", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "local"),
                     "--quiet"]) == 0
    local = _checkpoint_state(tmp_path / "local")
    first = load_log(run)
    per_round_local = local["env_steps"] / local["rounds"]
    assert per_round_local <= 4
    rows = (first["phase"] == "sac") & (first["updates"] <= 60)
    assert first["env_steps"][rows].max() > 1.6 * load_log(tmp_path / "local")["env_steps"][
        load_log(tmp_path / "local")["phase"] == "sac"].max()


def test_a_killed_rollout_worker_is_replaced_and_training_goes_on(tmp_path):
    """kill -9 of one worker's process mid-run: the learner replaces the actor and finishes."""
    _tiny_config(tmp_path, total_updates=80)
    r = in_namespace(python(f"""
        import os, signal
        from armada.train import TrainConfig, Trainer
        class KillOnce(Trainer):
            killed = False
            def collect_round(self):
                if not self.killed and self.state["rounds"] == 10:
                    pid = self.rollouts.pids()[1]
                    os.kill(pid, signal.SIGKILL)
                    self.killed = True
                    print("killed", pid)
                super().collect_round()
        cfg = TrainConfig.from_yaml({str(tmp_path / "tiny.yaml")!r})
        t = KillOnce(cfg, {str(tmp_path / "run")!r}, progress=False, ray_address="", workers=2)
        s = t.run()
        print("summary", s["updates"], s["worker_restarts"])
        import ray
        ray.shutdown()
    """), tmp_path)
    assert "killed" in r.stdout
    assert "summary 80 1" in r.stdout, r.stdout
    state = _checkpoint_state(tmp_path / "run")
    assert state["worker_restarts"] == 1 and len(state["workers"]) == 2


def test_plan_experts_and_training_across_a_head_and_a_second_node(tmp_path):
    """One cluster of two one-CPU nodes (``ray start --head`` and a second ``ray start --address``)
    runs plan-experts, with the local run's demonstrations, and a training run whose two one-CPU
    rollout workers take one node each."""
    assert cli.main(["generate-tasks", "--num", "40", "--chunk", "10", "--seed", "4", "--arms", "2-3",
                     "--out", str(tmp_path / "tasks")]) == 0
    _tiny_config(tmp_path)
    nodes = python("""
        import ray
        ray.init(address="127.0.0.1:6390", log_to_driver=False)
        alive = [n for n in ray.nodes() if n["Alive"]]
        assert len(alive) == 2, alive
        assert {n["NodeManagerAddress"] for n in alive} == {"127.0.0.1"}, alive
        print("nodes", len(alive))
    """)
    r = in_namespace(" && ".join([
        "trap 'ray stop --force >/dev/null 2>&1' EXIT",
        "ray start --head --port=6390 --num-cpus=1 --include-dashboard=false --disable-usage-stats >/dev/null",
        "ray start --address=127.0.0.1:6390 --num-cpus=1 --disable-usage-stats >/dev/null",
        nodes,
        "armada plan-experts --tasks tasks --out ray-experts --chunk 10 --threads 1 --ray 127.0.0.1:6390",
        "armada train --config tiny.yaml --out run --ray 127.0.0.1:6390 --workers 2 --quiet",
    ]), tmp_path)
    assert "nodes 2" in r.stdout
    assert cli.main(["plan-experts", "--tasks", str(tmp_path / "tasks"), "--out", str(tmp_path / "experts"),
                     "--chunk", "10", "--threads", "1"]) == 0
    same_experts(armada.ExpertSet.load(str(tmp_path / "ray-experts")), armada.ExpertSet.load(str(tmp_path / "experts")))
    assert "60 updates" in r.stdout and "2 rollout worker(s) on 2 Ray node(s)" in r.stdout, r.stdout
    armada.Policy.load(str(tmp_path / "run" / "policy.armadapl"))


def test_rollout_workers_that_cannot_start_raise_a_clear_error(tmp_path):
    """Two one-CPU workers on a one-CPU cluster: a message naming the shortfall, not a hang."""
    r = in_namespace(python("""
        import ray
        from armada import rollouts
        from armada.train import TrainConfig
        rollouts.START_TIMEOUT = 5.0
        ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
        cfg = TrainConfig.from_dict({"arms": [1, 1], "num_envs": 2})
        try:
            rollouts.RayRollouts(cfg, 2, "", 0, [], num_cpus=1)
        except RuntimeError as e:
            print("error:", e)
        ray.shutdown()
    """), tmp_path)
    assert "error: 2 rollout workers of 1 CPU(s) each did not start within 5 s; the cluster has 1 CPU(s)" in r.stdout
