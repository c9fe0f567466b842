"""armada.train: presets, the training loop with expert demonstrations on failure, atomic
checkpoints and resuming after kill -9, the `armada train` command."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import armada

learn = pytest.importorskip("armada._learn", reason="armada._learn not built (libtorch-dev not installed)")
from armada.train import PROFILE_PARTS, TrainConfig, Trainer, load_log, plot_learning_curves, train  # noqa: E402

# A run that exercises every phase in seconds.
TINY = dict(arms=[1, 1], num_envs=8, hidden=16, actor_widths=[16, 12], critic_widths=[16], batch=32, replay=5000,
            warmup=200, demo_buffer=5000, prefill_demonstrations=40, bc_updates=60, critic_warmup_updates=3,
            total_updates=40, log_every=5, checkpoint_every=10, eval_every=20, eval_tasks=8, torch_threads=1,
            expert_from="both", bc_lr=1e-3, expert_batch=4, bc_dagger_rounds=0)


def test_presets_load_and_bad_options_raise():
    paper = TrainConfig.from_yaml("paper")
    assert (paper.hidden, paper.batch, paper.actor_lr, paper.critic_lr, paper.gamma, paper.tau, paper.warmup,
            paper.replay, paper.alpha) == (256, 4096, 5e-4, 1e-3, 0.99, 0.001, 20000, 50000, 0.001)
    assert paper.expert_on_failure and paper.demo_buffer == 0 and paper.env == "curriculum"
    fast = TrainConfig.from_yaml("fast")
    assert fast.demo_buffer > 0 and fast.bc_updates > 0 and fast.critic_layer_norm
    warm = TrainConfig.from_yaml("paper-warm")  # the paper's SAC from the fast preset's warm start
    assert (warm.expert_into, warm.bc_weight, warm.demo_fraction, warm.actor_lr, warm.tau) == ("replay", 0, 0, 5e-4, 0.001)
    assert (warm.prefill_demonstrations, warm.bc_updates, warm.bc_dagger_rounds) == (
        fast.prefill_demonstrations, fast.bc_updates, fast.bc_dagger_rounds)
    with pytest.raises(ValueError, match="unknown training options"):
        TrainConfig.from_dict({"hiden": 3})
    with pytest.raises(ValueError, match="batch"):
        fast.replace(batch=0)
    with pytest.raises(ValueError, match="demo_fraction"):
        fast.replace(demo_fraction=1.5)
    with pytest.raises(ValueError, match="expert_clearance"):
        fast.replace(expert_clearance=-0.01)
    with pytest.raises(ValueError, match="demo_buffer"):
        paper.replace(bc_updates=10)
    with pytest.raises(FileNotFoundError):
        TrainConfig.from_yaml("no-such-preset")


def _random_transitions(reward_scale: float = 1.0, reward_offset: float = 0.0):
    """A replay buffer of 5 steps of 4 two-arm envs under random actions (rewards scaled)."""
    buf = armada._core.ReplayBuffer(1000, seed=0)
    env = armada.VecEnv(num_envs=4, arms=2)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        actions = np.random.default_rng(0).uniform(-0.2, 0.2, env.action_space.shape)
        nxt, _, term, _, info = env.step(actions)
        buf.add_batch(obs, actions, info["arm_rewards"] * reward_scale + reward_offset, nxt,
                      np.repeat(term[:, None], 2, 1))
        obs = nxt
    return buf


def test_sac_save_and_load_restore_the_learner(tmp_path):
    options = TrainConfig.from_dict(TINY).sac_options()
    a = learn.Sac(options)
    buf = _random_transitions()
    for _ in range(3):
        a.update(buf.sample(16))
    a.save(str(tmp_path / "sac.pt"))
    b = learn.Sac(options.__class__())  # default sizes: loading must refuse them
    with pytest.raises(ValueError, match="cannot load"):
        b.load(str(tmp_path / "sac.pt"))
    c = learn.Sac(TrainConfig.from_dict({**TINY, "seed": 5}).sac_options())
    c.load(str(tmp_path / "sac.pt"))
    assert c.updates == 3
    for k, v in a.actor_arrays().items():
        np.testing.assert_array_equal(c.actor_arrays()[k], v)
    with pytest.raises(ValueError, match="cannot load"):
        c.load(str(tmp_path / "missing.pt"))


def test_q_normalisation_scales_only_the_actors_sac_terms():
    """bc_normalize_q divides the actor's (alpha log pi - Q) by the batch's mean |Q|: the critics'
    step is the same, the actor's loss is not, and it stays O(1) as rewards (and Q) grow."""
    buf = _random_transitions(reward_scale=100, reward_offset=50)
    batch = buf.sample(64)
    stats = {}
    for normalize in (False, True):
        sac = learn.Sac(TrainConfig.from_dict({**TINY, "bc_normalize_q": normalize}).sac_options())
        stats[normalize] = [sac.update(batch) for _ in range(300)]
    assert stats[True][0]["critic_loss"] == stats[False][0]["critic_loss"]
    # Rewards near 50 per step drive Q up: the plain actor loss follows it, the normalised one
    # stays near -1 (its Q term over its own mean |Q|).
    assert stats[False][-1]["q_mean"] > 5 and stats[False][-1]["actor_loss"] < -5
    assert -1.05 < stats[True][-1]["actor_loss"] < -0.95


def test_replay_buffer_snapshot_round_trip(tmp_path):
    buf = armada._core.ReplayBuffer(100, seed=3)
    env = armada.VecEnv(num_envs=3, arms=(1, 3), max_arms=3)
    obs, _ = env.reset(seed=1)
    actions = np.zeros(env.action_space.shape)
    nxt, _, term, _, info = env.step(actions)
    buf.add_batch(obs, actions, info["arm_rewards"], nxt, np.repeat(term[:, None], 3, 1))
    buf.save(str(tmp_path / "b.bin"))
    other = armada._core.ReplayBuffer(100, seed=9)
    other.load(str(tmp_path / "b.bin"))
    other.rng_state = buf.rng_state
    x, y = buf.sample(10), other.sample(10)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k])
    with pytest.raises(ValueError):
        other.rng_state = "not a state"
    (tmp_path / "bad.bin").write_bytes(b"garbage")
    with pytest.raises(ValueError):
        other.load(str(tmp_path / "bad.bin"))


def test_training_runs_every_phase_and_writes_a_loadable_policy(tmp_path):
    run = tmp_path / "run"
    summary = train(TrainConfig.from_dict(TINY), out=run, progress=False)
    assert summary["updates"] == 40 and summary["bc_steps"] == 60 and summary["critic_warmup_done"] == 3
    # Every failed episode's task was planned and its demonstration stored.
    assert summary["expert_tasks"] >= 40 + 4 and summary["expert_stored"] > 40
    assert summary["episodes"] > 0 and summary["transitions"] > 200
    # The profile accounts for the wall time: every part measured, the shares summing to 1.
    prof = summary["profile"]
    assert set(prof) == set(PROFILE_PARTS) | {"python"}
    assert all(prof[k]["seconds"] > 0 for k in ("updates", "act", "env", "expert", "eval", "checkpoint"))
    assert abs(sum(v["share"] for v in prof.values()) - 1.0) < 0.02
    assert json.loads((run / "profile.json").read_text()) == prof
    policy = armada.Policy.load(str(run / "policy.armadapl"))
    assert policy.hidden == 16
    assert (run / "best.armadapl").exists() and (run / "bc.armadapl").exists()
    log = load_log(run)
    bc = (log["phase"] == "bc") & np.isnan(log["eval_success"])
    assert bc.sum() == 12 and log["bc_loss"][bc][-1] < log["bc_loss"][bc][0]  # cloning fits the demonstrations
    assert np.isfinite(log["eval_success"][log["phase"] == "bc"]).sum() == 1  # the warm start is evaluated
    sac = log["phase"] == "sac"
    assert np.all(np.diff(log["updates"][sac]) > 0) and np.all(np.diff(log["env_steps"][sac]) >= 0)
    assert np.isfinite(log["eval_success"][sac]).sum() == 2  # updates 20 and 40
    assert log["phase"][-1] == "final"
    kept = [p for p in (run / "checkpoints").iterdir() if p.is_dir()]
    assert len(kept) == 2 and (run / "checkpoints" / "latest").read_text() in {p.name for p in kept}
    with pytest.raises(FileExistsError):
        Trainer(TrainConfig.from_dict(TINY), run, progress=False)
    with pytest.raises(ValueError, match="another config"):
        Trainer(TrainConfig.from_dict({**TINY, "seed": 1}), run, resume=True, progress=False)
    # The budget may grow on resume: the run continues to the new total.
    more = train(None, out=run, resume=True, progress=False, total_updates=50, torch_threads=2)
    assert more["updates"] == 50 and TrainConfig.from_yaml(run / "config.yaml").total_updates == 50
    fig = plot_learning_curves({"tiny": run}, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 1000 and len(fig.axes) == 2


def test_training_with_a_mixture_actor_writes_a_mixture_policy(tmp_path):
    run = tmp_path / "mix"
    cfg = TrainConfig.from_dict({**TINY, "components": 3, "min_variance": 1e-4, "planner": {"temperature": 1.0},
                                 "total_updates": 20})
    assert cfg.sac_options().actor_widths == [16, 39]
    summary = train(cfg, out=run, progress=False)
    assert summary["updates"] == 20
    policy = armada.Policy.load(str(run / "policy.armadapl"))
    assert policy.components == 3 and policy.temperature == 0  # the sampling is the evaluation's, not the file's
    log = load_log(run)
    bc = (log["phase"] == "bc") & np.isnan(log["eval_success"])
    assert log["bc_loss"][bc][-1] < log["bc_loss"][bc][0]  # the likelihood fit
    for bad in ({"components": 0}, {"planner": {"temperature": 1.0}}, {"components": 2, "planner": {"temperature": -1.0}}):
        with pytest.raises(ValueError):
            TrainConfig.from_dict({**TINY, **bad})


@pytest.mark.parametrize("into", ["replay", "demonstrations"])
def test_on_failure_demonstrations_go_where_expert_into_says(tmp_path, into):
    # "replay": the paper's semantics beside a warm-start demonstration buffer, which then holds
    # the warm start's demonstrations alone; "demonstrations": they join that buffer.
    cfg = TrainConfig.from_dict({**TINY, "expert_into": into, "demo_fraction": 0.0, "eval_every": 0,
                                 "total_updates": 30})
    trainer = Trainer(cfg, tmp_path / into, progress=False)
    trainer.run()
    s = trainer.state
    assert s["expert_stored"] > 40  # the prefill's demonstrations and the on-failure ones
    log = load_log(tmp_path / into)
    warm = log["demonstrations"][log["phase"] == "bc"][-1]
    # SAC's failures were planned and stored somewhere
    assert log["expert_stored"][-1] > log["expert_stored"][log["phase"] == "bc"][-1]
    final = len(trainer.demos)
    if into == "replay":
        assert final == warm, "on-failure demonstrations must not enter the demonstration buffer"
    else:
        assert final > warm
    with pytest.raises(ValueError, match="expert_into"):
        TrainConfig.from_dict({**TINY, "expert_into": "elsewhere"})
    with pytest.raises(ValueError, match="demo_buffer"):
        TrainConfig.from_dict({**TINY, "demo_buffer": 0, "prefill_demonstrations": 0, "bc_updates": 0,
                               "expert_into": "demonstrations"})


def test_training_with_a_seed_is_repeatable(tmp_path):
    """Two runs of one config and seed on one libtorch thread: the same log (losses, outcomes,
    evaluations) and bit-identical policies after a few hundred updates."""
    cfg = TrainConfig.from_dict({**TINY, "total_updates": 240, "checkpoint_every": 120, "eval_every": 120})
    a = tmp_path / "a"
    b = tmp_path / "b"
    train(cfg, out=a, progress=False)
    train(cfg, out=b, progress=False)
    la, lb = load_log(a), load_log(b)
    for name in ("updates", "env_steps", "episodes", "critic_loss", "actor_loss", "bc_loss", "eval_success", "q_mean"):
        np.testing.assert_array_equal(la[name], lb[name], err_msg=name)
    pa = armada.Policy.load(str(a / "policy.armadapl")).arrays()
    pb = armada.Policy.load(str(b / "policy.armadapl")).arrays()
    assert pa.keys() == pb.keys()
    for k in pa:
        np.testing.assert_array_equal(np.asarray(pa[k]), np.asarray(pb[k]), err_msg=k)


def test_warm_start_with_features_and_dagger_rounds(tmp_path):
    run = tmp_path / "run"
    config = TrainConfig.from_dict({**TINY, "arms": [1, 2], "features": ["relative_target"], "bc_dagger_rounds": 2,
                                    "expert_clearance": 0.02,
                                    "bc_dagger_tasks": 6, "bc_dagger_states": 2, "bc_dagger_updates": 10,
                                    "total_updates": 10, "eval_every": 0})
    summary = train(config, out=run, progress=False)
    assert summary["bc_steps"] == 60 + 2 * 10 and summary["dagger_rounds"] == 2
    assert armada.Policy.load(str(run / "bc.armadapl")).features == ["relative_target"]
    assert armada.Policy.load(str(run / "policy.armadapl")).features == ["relative_target"]
    log = load_log(run)
    dagger = np.flatnonzero(log["phase"] == "dagger")
    assert len(dagger) == 2
    # Each round adds the expert's demonstrations from the visited states of failed episodes.
    assert log["demonstrations"][dagger[1]] > log["demonstrations"][dagger[0] - 1]
    evaluated = np.flatnonzero(np.isfinite(log["eval_success"]))
    assert np.isfinite(log["eval_success_1"][evaluated[-1]]) and np.isfinite(log["eval_success_2"][evaluated[-1]])
    with pytest.raises(ValueError, match="input features"):
        config.replace(features=["relative_goal"])
    with pytest.raises(ValueError, match="bc_dagger_rounds"):
        TrainConfig.from_dict({**TINY, "bc_updates": 0, "bc_dagger_rounds": 1})


def test_warm_start_demonstrations_carry_the_training_rewards(tmp_path):
    """The warm start's rollouts and demonstrations run at the evaluation's tolerances with the
    training env's rewards: the team-reward env (no per-arm reach reward) stays so."""
    from armada.train import Trainer
    team = Trainer(TrainConfig.from_dict({**TINY, "env": "team-2cm"}), out=tmp_path / "a", progress=False)
    judged = team.expert.judged_config()
    assert judged.reach_reward == 0.0 and judged.team_reward == 1.0 and not judged.curriculum.enabled
    assert (judged.position_tolerance, judged.orientation_tolerance) == (0.02, 0.1)
    paper = Trainer(TrainConfig.from_dict({**TINY, "env": "curriculum"}), out=tmp_path / "b", progress=False)
    assert paper.expert.judged_config().reach_reward == 0.01 and not paper.expert.judged_config().curriculum.enabled


def test_a_run_continues_from_its_small_state_on_a_fresh_machine(tmp_path):
    from armada.train import export_state
    run, moved = tmp_path / "run", tmp_path / "committed"
    first = train(TrainConfig.from_dict({**TINY, "eval_every": 0}), out=run, progress=False)
    files = export_state(run, moved)
    assert len(files) == 5 and not list(moved.rglob("*.bin"))  # no buffers travel
    assert sum(f.stat().st_size for f in files) < 5e6
    from armada.cli import main
    assert main(["train", "--out", str(run), "--export-state", str(tmp_path / "via-cli")]) == 0
    assert (tmp_path / "via-cli" / "checkpoints" / "latest").read_text() == (run / "checkpoints" / "latest").read_text()
    more = train(None, out=moved, resume=True, progress=False, total_updates=60)
    assert more["updates"] == 60 and more["bc_steps"] == 60 and more["rebuilt_buffers"] == 1
    # The warm-start demonstrations were replanned (40 more tasks), the learner went on from its
    # saved update count, and the log kept the first part's rows.
    assert more["expert_tasks"] >= first["expert_tasks"] + 40
    log = load_log(moved)
    assert log["updates"][log["phase"] == "sac"].max() == 60 and (log["phase"] == "bc").sum() >= 12
    with pytest.raises(FileNotFoundError):
        export_state(tmp_path / "nothing", tmp_path / "x")
    # Checkpoints without the demonstration buffer resume the same way, in place.
    lean = tmp_path / "lean"
    train(TrainConfig.from_dict({**TINY, "eval_every": 0, "checkpoint_demonstrations": False}), out=lean,
          progress=False)
    assert not list((lean / "checkpoints").rglob("demos.bin")) and list((lean / "checkpoints").rglob("replay.bin"))
    again = train(None, out=lean, resume=True, progress=False, total_updates=50)
    assert again["updates"] == 50 and again["rebuilt_buffers"] == 1


def test_kill_9_then_resume_loses_at_most_one_interval(tmp_path):
    run = tmp_path / "run"
    sets = [f"{k}={v}" for k, v in {**TINY, "total_updates": 400, "eval_every": 0, "eval_tasks": 0,
                                     "checkpoint_every": 20}.items()]
    args = [sys.executable, "-m", "armada.cli", "train", "--out", str(run), "--quiet"]
    for s in sets:
        args += ["--set", s.replace(" ", "")]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    latest = run / "checkpoints" / "latest"
    deadline = time.time() + 120
    # Kill once SAC checkpoints exist (the name holds the update count first).
    while time.time() < deadline and proc.poll() is None:
        if latest.exists() and int(latest.read_text().split("-")[1]) >= 40:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stdout.read().decode()
    time.sleep(0.3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    name = latest.read_text()
    saved_updates = int(name.split("-")[1])
    rows_before = load_log(run)
    assert rows_before["updates"].max() < saved_updates + 20 + 5  # it died within the next interval
    out = subprocess.run([sys.executable, "-m", "armada.cli", "train", "--out", str(run), "--resume", "--quiet"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    log = load_log(run)
    sac = ~np.isin(log["phase"], ("bc", "dagger"))
    updates = log["updates"][sac]
    # One row per log interval, none repeated or missing across the kill.
    assert np.all(np.diff(updates[:-1]) == 5) and updates[-1] == 400
    assert np.all(np.diff(log["wall_time"]) >= 0)
    assert "400 updates" in out.stdout


def test_cli_train_reports_bad_options(tmp_path):
    from armada.cli import main
    assert main(["train", "--out", str(tmp_path / "x"), "--set", "nosuch=1", "--quiet"]) == 2
    assert main(["train", "--out", str(tmp_path / "x"), "--resume", "--set", "batch=3"]) == 2
    assert main(["train", "--out", str(tmp_path / "x"), "--resume", "--config", "fast"]) == 2
    assert main(["train", "--out", str(tmp_path / "empty"), "--resume", "--quiet"]) == 2
    assert main(["train", "--out", str(tmp_path / "empty"), "--export-state", str(tmp_path / "to")]) == 2
    # Several rollout workers are Ray actors: without --ray, or with none, a message.
    assert main(["train", "--out", str(tmp_path / "w"), "--workers", "2", "--quiet"]) == 2
    assert main(["train", "--out", str(tmp_path / "w"), "--workers", "0", "--ray", "--quiet"]) == 2
    assert not (tmp_path / "w").exists()
    with pytest.raises(ValueError, match="needs Ray"):
        Trainer(TrainConfig.from_dict(TINY), tmp_path / "w2", progress=False, workers=2)


def test_plot_training_script_compares_runs(tmp_path):
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[2]
    script, log = root / "research" / "plot_training.py", root / "docs" / "results" / "training" / "fast-mix.csv"
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.csv").write_text(log.read_text())
    out = tmp_path / "curves.png"
    subprocess.run([sys.executable, str(script), "--out", str(out), f"csv={log}", f"dir={run}"], check=True,
                   capture_output=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run([sys.executable, str(script), "--out", str(out), "no-label"], capture_output=True, text=True)
    assert bad.returncode != 0 and "LABEL=PATH" in bad.stderr
    missing = subprocess.run([sys.executable, str(script), "--out", str(out), f"x={tmp_path / 'none'}"],
                             capture_output=True, text=True)
    assert missing.returncode != 0 and "neither a log CSV" in missing.stderr


@pytest.mark.parametrize("team", [{}, {"homing": 0.05, "safety": {"lead": 2.0, "resolution": 0.05, "yield_step": 1.0,
                                                                "slide": 0.5, "yield_progress": 0.005}}])
def test_the_planner_spec_is_part_of_the_env_when_training_with_it(tmp_path, team):
    """A planner with a filter (and homing): the env steps the homed, filtered actions while the
    replay buffer keeps the actions before them, the evaluations run the whole spec, and its time
    is profiled; every filter option reaches the filter."""
    from armada.rollouts import RolloutWorker
    spec = armada.PlannerSpec(homing=team.get("homing", 0.0), safety={"clearance": 0.01, **team.get("safety", {})})
    cfg = TrainConfig.from_dict({**TINY, "arms": [4, 4], "num_envs": 16, "planner": spec.to_dict()})
    assert cfg.planner == spec and TrainConfig.from_dict(cfg.to_dict()).planner == spec
    worker = RolloutWorker(cfg, env_seed=5)
    policy = armada.Policy.from_arrays(learn.Sac(cfg.sac_options()).actor_arrays())
    twin = armada.VecEnv(num_envs=16, config=cfg.env, arms=(4, 4), mode="static", max_arms=4)
    obs, _ = twin.reset(seed=5)
    plain = RolloutWorker(cfg.replace(planner=armada.PlannerSpec()), env_seed=5)  # the same stream, no filter
    scaled = 0
    reference = spec.safety_filter()
    for step in range(6):
        out = worker.collect(1, policy)
        if step == 0:  # the same observations and noise: the same raw actions
            np.testing.assert_array_equal(out["actions"], plain.collect(1, policy)["actions"])
        # The stored actions are the raw ones: the policy's mean plus the worker's noise ...
        raw = out["actions"].reshape(16, 4, 6)
        if spec.homing > 0:
            raw = armada.Homing(None, spec.homing).apply(obs, raw)
        filtered, applied = reference.filter(obs, raw)
        scaled += int((applied < 1).sum())
        # ... and the env stepped them through homing and the filter: the twin env, stepped with
        # the filtered actions, reaches the worker's next observations.
        obs, _, term, trunc, _ = twin.step(filtered)
        np.testing.assert_array_equal(out["next_obs"], obs["sequence"].reshape(64, *obs["sequence"].shape[2:]))
        if (term | trunc).any():
            break  # the next step's transitions leave out the envs that reset
    assert scaled > 0, "the test needs steps in which the filter scales actions down"
    assert worker.safety.options == spec.safety
    with pytest.raises(ValueError, match="clearance"):
        TrainConfig.from_dict({**TINY, "planner": {"safety": {"clearance": -0.01}}})
    with pytest.raises(ValueError, match="unknown safety filter option"):
        TrainConfig.from_dict({**TINY, "planner": {"safety": {"leed": 1.0}}})
    summary = train(TrainConfig.from_dict({**TINY, "arms": [1, 2], "planner": spec.to_dict()}), out=tmp_path / "run",
                    progress=False)
    assert summary["profile"]["safety"]["seconds"] > 0


def test_training_runs_the_shipped_planner_and_reads_older_configs():
    # "planner: ur5" is the shipped policy's spec, whole (its temperature needs a mixture head).
    mixture = {**TINY, "components": 4, "min_variance": 1e-4}
    assert TrainConfig.from_dict({**mixture, "planner": "ur5"}).planner == armada.pretrained_spec()
    with pytest.raises(ValueError, match="mixture"):
        TrainConfig.from_dict({**TINY, "planner": "ur5"})
    # The flat options of older configs (committed run directories) become the spec.
    old = TrainConfig.from_dict({**TINY, "eval_temperature": 2.0, "components": 2, "safety": 0.01, "safety_lead": 2.0,
                                 "safety_yield": 1.0})
    assert old.planner == armada.PlannerSpec(temperature=2.0, safety={"clearance": 0.01, "lead": 2.0,
                                                                      "yield_step": 1.0})
    assert TrainConfig.from_dict({**TINY, "safety": 0.0}).planner == armada.PlannerSpec()
    with pytest.raises(ValueError, match="need the safety filter"):
        TrainConfig.from_dict({**TINY, "safety_lead": 1.0})
    with pytest.raises(ValueError, match="not both"):
        TrainConfig.from_dict({**TINY, "safety": 0.01, "planner": {}})
    # Every committed run's config still reads, the filtered runs' flat options into their spec.
    runs = sorted((Path(__file__).resolve().parents[2] / "docs" / "results" / "training").glob("*.yaml"))
    assert len(runs) > 10
    specs = {run.stem: TrainConfig.from_yaml(run).planner for run in runs}
    assert specs["fast-mix4-team"] == armada.PlannerSpec(temperature=2.0, safety={
        "clearance": 0.01, "lead": 2.0, "resolution": 0.05, "yield_step": 1.0})
    assert specs["fast-mix"] == armada.PlannerSpec()


def test_options_take_numbers_written_as_strings_and_name_bad_types():
    # YAML 1.1 reads 1e-4 as a string: `--set min_variance=1e-4` failed with a TypeError.
    cfg = TrainConfig.from_dict({**TINY, "min_variance": "1e-4", "components": "2", "batch": np.int64(16)})
    assert (cfg.min_variance, cfg.components, cfg.batch) == (1e-4, 2, 16)
    assert type(cfg.batch) is int and type(cfg.min_variance) is float
    with pytest.raises(ValueError, match="min_variance to be a number"):
        TrainConfig.from_dict({**TINY, "min_variance": "small"})
    with pytest.raises(ValueError, match="batch to be an integer"):
        TrainConfig.from_dict({**TINY, "batch": 2.5})


@pytest.mark.parametrize("phase", ["warm start", "sac"])
def test_a_signal_stops_the_run_with_a_checkpoint_and_resume_continues_it(tmp_path, phase):
    """SIGINT (or SIGTERM) during training: the run stops after the step in progress, writes a
    checkpoint and returns stopped; resume finishes it from there, and the handlers are restored."""
    import os
    import signal
    import threading
    cfg = TrainConfig.from_dict({**TINY, "bc_updates": 100000 if phase == "warm start" else 60,
                                 "total_updates": 100000, "eval_every": 0})
    before = signal.getsignal(signal.SIGINT)
    timer = threading.Timer(4.0, os.kill, (os.getpid(), signal.SIGINT if phase == "sac" else signal.SIGTERM))
    timer.start()
    try:
        summary = train(cfg, out=tmp_path / "run", progress=False)
    finally:
        timer.cancel()
    assert summary["stopped"] and signal.getsignal(signal.SIGINT) is before
    if phase == "sac":
        assert 0 < summary["updates"] < 100000 and (tmp_path / "run" / "policy.armadapl").exists()
    else:
        assert summary["updates"] == 0 and 0 < summary["bc_steps"] < 100000
    latest = (tmp_path / "run" / "checkpoints" / "latest").read_text().strip()
    assert latest
    if phase == "sac":  # resume with a smaller budget: it continues from the checkpoint
        resumed = train(None, out=tmp_path / "run", resume=True, progress=False,
                        total_updates=summary["updates"] + 5)
        assert not resumed.get("stopped") and resumed["updates"] == summary["updates"] + 5
    else:  # the warm start goes on from its step for another second or so
        resumed = train(None, out=tmp_path / "run", resume=True, progress=False,
                        time_limit=summary["wall_time"] + 1.0)
        assert not resumed.get("stopped") and resumed["bc_steps"] > summary["bc_steps"]
    assert resumed["resumes"] == 1
