"""The replay buffer of variable-length sequences, demonstrations as transitions, and behaviour
cloning (libtorch)."""

import numpy as np
import pytest

import armada
from armada import _core


def test_replay_buffer_stores_env_steps_without_padding():
    env = armada.VecEnv(num_envs=4, tasks=armada.generate_tasks(8, arms=(1, 3), seed=2))
    buf = _core.ReplayBuffer(1000, seed=1)
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    total_len = 0
    for _ in range(5):
        actions = rng.uniform(-0.2, 0.2, env.action_space.shape)
        nxt, _, term, trunc, info = env.step(actions)
        terminal = np.repeat(term[:, None], env.max_arms, axis=1)
        added = buf.add_batch(obs, actions, info["arm_rewards"], nxt, terminal)
        both = (obs["length"] > 0) & (nxt["length"] > 0)
        assert added == both.sum()
        total_len += (obs["length"][both] + nxt["length"][both]).sum()
        obs = nxt
    assert buf.elements == total_len  # exactly the sequence elements, no padding
    batch = buf.sample(32)
    S = batch["obs"].shape[1]
    assert S >= max(batch["length"].max(), batch["next_length"].max())
    for b in range(32):
        assert not batch["obs"][b, batch["length"][b]:].any()
    with pytest.raises(ValueError, match="empty"):
        _core.ReplayBuffer(10).sample(1)
    # Sequences of no elements are refused (they divided by zero: found by the replay_add fuzz target).
    empty = {"sequence": np.zeros((2, 0, 107), np.float32), "length": np.zeros(2, np.int32)}
    with pytest.raises(ValueError, match="at least one element"):
        buf.add_batch(empty, np.zeros((2, 6)), np.zeros(2), empty, np.zeros(2, np.uint8))
    # Lengths past S read past a slot's row (the ASan build of the extension found it), and a next
    # observation of another shape was read with this one's row stride: both are refused.
    one = {"sequence": np.ones((2, 1, 107), np.float32), "length": np.array([1, 2], np.int32)}
    n_before = len(buf)
    with pytest.raises(ValueError, match=r"lengths in \[0, 1\]"):
        buf.add_batch(one, np.zeros((2, 6)), np.zeros(2), {**one, "length": np.ones(2, np.int32)}, np.zeros(2, np.uint8))
    other = {"sequence": np.ones((1, 2, 107), np.float32), "length": np.ones(1, np.int32)}
    with pytest.raises(ValueError, match="equal shape"):
        buf.add_batch({**one, "length": np.ones(2, np.int32)}, np.zeros((2, 6)), np.zeros(2), other, np.zeros(2, np.uint8))
    assert len(buf) == n_before


def test_recorded_demonstrations_replay_the_expert():
    tasks = armada.generate_tasks(6, arms=2, seed=4)
    buf = _core.ReplayBuffer(10000)
    from armada.bc import collect_demonstrations
    stats = collect_demonstrations(tasks, buf, threads=1)
    assert stats["planned"] >= 5 and stats["reached"] == stats["planned"]
    batch = buf.sample(64)
    assert np.abs(batch["actions"]).max() <= 0.5 + 1e-6  # expert steps are at most 0.5 rad
    assert batch["terminal"].any() or len(buf) > 64


learn = pytest.importorskip("armada._learn", reason="armada._learn not built (libtorch-dev not installed)")


def test_behaviour_cloning_fits_a_batch_and_exports_to_the_eigen_policy():
    learn.set_num_threads(1)
    tasks = armada.generate_tasks(10, arms=1, seed=5)
    buf = _core.ReplayBuffer(10000, seed=2)
    from armada.bc import collect_demonstrations
    collect_demonstrations(tasks, buf, threads=1)
    batch = buf.sample(64)
    bc = learn.BehaviourCloning(hidden=32, widths=[32, 12], lr=3e-3, seed=0)
    first = bc.update(batch["obs"], batch["length"], batch["actions"])
    for _ in range(150):
        last = bc.update(batch["obs"], batch["length"], batch["actions"])
    assert last < 0.3 * first
    policy = armada.Policy.from_arrays(bc.arrays())
    actor = learn.TorchActor(bc.arrays())
    np.testing.assert_allclose(policy.forward(batch["obs"], batch["length"]),
                               actor.forward(batch["obs"], batch["length"]), atol=1e-5)


def _two_answer_batch(rng, n=256):
    """One observation, two expert answers: joint 0 moves +0.3 or -0.3 rad (as two ways round a
    neighbour would), joint 1 always 0.1."""
    obs = np.zeros((n, 1, 107), np.float32)
    obs[:, 0] = np.random.default_rng(0).normal(size=107).astype(np.float32) * 0.1
    actions = np.zeros((n, 6), np.float32)
    actions[:, 0] = np.where(rng.random(n) < 0.5, 0.3, -0.3)
    actions[:, 1] = 0.1
    return obs, np.ones(n, np.int32), actions


def test_a_mixture_clone_keeps_two_answers_where_the_squared_error_averages_them(tmp_path):
    learn.set_num_threads(1)
    rng = np.random.default_rng(1)
    acted = {}
    for k in (1, 4):
        bc = learn.BehaviourCloning(hidden=32, widths=[64, 12 if k == 1 else 13 * k], lr=3e-3, seed=0, components=k)
        for _ in range(400):
            bc.update(*_two_answer_batch(rng))
        policy = armada.Policy.from_arrays(bc.arrays())
        assert policy.components == k and policy.output_size == (12 if k == 1 else 52)
        obs, length, _ = _two_answer_batch(rng, 4)
        acted[k] = policy.act(obs, length)
        # The file keeps the head.
        policy.save(str(tmp_path / f"k{k}.armadapl"))
        back = armada.Policy.load(str(tmp_path / f"k{k}.armadapl"))
        assert back.components == k
        np.testing.assert_array_equal(back.act(obs, length), acted[k])
    assert abs(acted[1][0, 0]) < 0.1  # the mean of +0.3 and -0.3: neither answer
    assert abs(abs(acted[4][0, 0]) - 0.3) < 0.03  # one of the two answers
    np.testing.assert_allclose(acted[4][:, 1], 0.1, atol=0.02)


def test_the_mixture_loss_is_the_actions_negative_log_likelihood():
    learn.set_num_threads(1)
    k, lo, hi = 3, 1e-3, 0.2
    bc = learn.BehaviourCloning(hidden=16, widths=[16, 13 * k], lr=1e-3, seed=2, components=k, min_variance=lo,
                                max_variance=hi)
    obs, length, actions = _two_answer_batch(np.random.default_rng(3), 32)
    out = learn.TorchActor(bc.arrays()).forward(obs, length).astype(np.float64)
    mean = out[:, :6 * k].reshape(-1, k, 6)
    var = lo + (hi - lo) * 0.5 * (out[:, 6 * k:12 * k].reshape(-1, k, 6) + 1)
    logits = _core.MIXTURE_LOGIT_SCALE * out[:, 12 * k:]
    log_w = logits - np.log(np.exp(logits).sum(1, keepdims=True))
    log_density = (-0.5 * ((actions[:, None] - mean) ** 2 / var + np.log(var) + np.log(2 * np.pi))).sum(2)
    expected = -np.log(np.exp(log_w + log_density).sum(1)).mean()
    assert bc.update(obs, length, actions) == pytest.approx(expected, rel=1e-4)


def test_bad_mixture_heads_are_refused():
    with pytest.raises(ValueError, match="52 outputs"):
        learn.BehaviourCloning(hidden=8, widths=[8, 12], components=4)
    with pytest.raises(ValueError, match="components"):
        learn.BehaviourCloning(hidden=8, widths=[8, 12], components=0)
    with pytest.raises(ValueError, match="variance"):
        learn.BehaviourCloning(hidden=8, widths=[8, 26], components=2, min_variance=0.0)
    from armada.bc import BCOptions, train_bc
    with pytest.raises(ValueError, match="components"):
        train_bc(armada.generate_tasks(2, arms=1, seed=0), BCOptions(components=0), progress=False)
    arrays = armada.Policy.random(hidden=8, mlp=[8], components=2).arrays()
    arrays["components"] = np.array([3])
    with pytest.raises(ValueError, match="mixture head of 3 components"):
        armada.Policy.from_arrays(arrays)
    options = learn.SacOptions()
    options.actor_widths = [32, 26]
    with pytest.raises(ValueError, match="last actor width 12"):
        learn.Sac(options)


def _bc_term_fit(options, batch, updates):
    """A learner with ``options`` updated ``updates`` more times on ``batch``, every row flagged as
    a demonstration: (learner, flagged batch, first bc_loss, last bc_loss)."""
    sac = learn.Sac(options)
    flagged = {**batch, "demonstration": np.ones(len(batch["length"]), np.float32)}
    first = last = sac.update(flagged)["bc_loss"]
    for _ in range(updates):
        last = sac.update(flagged)["bc_loss"]
    return sac, flagged, first, last


def test_sac_update_learns_on_a_fixed_batch_and_exports_the_actor():
    learn.set_num_threads(1)
    tasks = armada.generate_tasks(8, arms=(1, 2), seed=6)
    buf = _core.ReplayBuffer(10000, seed=3)
    from armada.bc import collect_demonstrations
    collect_demonstrations(tasks, buf, threads=1)
    options = learn.SacOptions()
    options.hidden, options.actor_widths, options.critic_widths = 32, [32, 12], [32]
    options.tau = 0.05
    sac = learn.Sac(options)
    batch = buf.sample(128)
    first = sac.update(batch)
    for _ in range(60):
        stats = sac.update(batch)
    assert sac.updates == 61
    assert stats["critic_loss"] < first["critic_loss"]
    assert set(stats) == {"critic_loss", "actor_loss", "q_mean", "log_prob", "bc_loss"}
    assert stats["bc_loss"] == 0.0  # no bc_weight, no demonstration flags
    # The behaviour-cloning term pulls the action mean toward the demonstrations' actions.
    options.bc_weight = 10.0
    anchored, flagged, first_bc, last_bc = _bc_term_fit(options, batch, 60)
    assert 0 < last_bc < 0.5 * first_bc
    # Critic-only updates leave the actor alone.
    before = anchored.actor_arrays()
    anchored.update(flagged, update_actor=False)
    for k, v in anchored.actor_arrays().items():
        np.testing.assert_array_equal(v, before[k])
    policy = armada.Policy.from_arrays(sac.actor_arrays())
    actions = policy.act(batch["obs"], batch["length"])
    assert actions.shape == (128, 6) and np.abs(actions).max() <= 1.0


def test_sac_with_a_mixture_actor_learns_through_the_mixture_weights():
    learn.set_num_threads(1)
    tasks = armada.generate_tasks(8, arms=(1, 2), seed=6)
    buf = _core.ReplayBuffer(10000, seed=3)
    from armada.bc import collect_demonstrations
    collect_demonstrations(tasks, buf, threads=1)
    k = 3
    options = learn.SacOptions()
    options.hidden, options.actor_widths, options.critic_widths = 32, [32, 13 * k], [32]
    options.components, options.min_variance, options.tau = k, 1e-4, 0.05
    sac = learn.Sac(options)
    batch = buf.sample(128)
    logits = slice(12 * k, 13 * k)
    before = sac.actor_arrays()
    first = sac.update(batch)
    for _ in range(40):
        stats = sac.update(batch)
    assert stats["critic_loss"] < first["critic_loss"] and np.isfinite(stats["actor_loss"])
    after = sac.actor_arrays()
    # The actor's loss reaches the mixture logits' weights.
    assert np.abs(after["mlp.1.weight"][logits] - before["mlp.1.weight"][logits]).max() > 1e-4
    policy = armada.Policy.from_arrays(after)
    assert policy.components == k and policy.output_size == 13 * k
    np.testing.assert_allclose(policy.forward(batch["obs"], batch["length"]),
                               learn.TorchActor(after).forward(batch["obs"], batch["length"]), atol=1e-5)
    # Cloning terms are the likelihood's: bc_update and the bc_weight term both fit the actions.
    options.bc_weight = 1.0
    _, _, first_bc, last_bc = _bc_term_fit(options, batch, 40)
    assert last_bc < first_bc - 1.0  # a negative log-likelihood: it falls below 0 as the fit sharpens
    cloned = learn.Sac(options)
    losses = [cloned.bc_update(batch) for _ in range(40)]
    assert losses[-1] < losses[0] - 1.0
    options.actor_widths = [32, 12]
    with pytest.raises(ValueError, match="last actor width 39"):
        learn.Sac(options)


def test_behaviour_cloning_with_features_and_dagger_labels_visited_states():
    learn.set_num_threads(1)
    from armada.bc import BCOptions, label_visited_states, train_bc
    tasks = armada.generate_tasks(12, arms=2, seed=7)
    opts = BCOptions(hidden=16, widths=(16, 12), updates=20, batch=32, threads=1, features=("relative_target",),
                     dagger_rounds=2, dagger_tasks=6, dagger_states=3, dagger_updates=10)
    policy, report = train_bc(tasks, opts, progress=False)
    assert policy.features == ["relative_target"]
    assert report["loss"][-1][0] == 40 and len(report["dagger"]) == 2
    first = report["dagger"][0]
    # An untrained clone fails its tasks, so each of the 6 episodes gives 3 visited states, and the
    # expert plans from (nearly) all of them; every stored execution adds transitions.
    assert first["states"] == 18 and first["planned"] >= 15 and first["stored"] >= 1
    assert report["dagger"][1]["transitions"] > report["demonstrations"]["transitions"]
    # The visited states are configurations the episodes passed through: the first is the start.
    r = armada.run_episodes(policy, tasks.select(range(4)), visited=600, threads=1)
    for k in range(4):
        states = r["visited"][k]
        assert states.shape[1:] == (2, 6) and 1 <= len(states) <= r["steps"][k] + 1
        np.testing.assert_allclose(states[0], tasks[k].start)
    buf = _core.ReplayBuffer(10000)
    info = label_visited_states(policy, tasks.select(range(4)), buf, states=2, threads=1)
    assert info["episodes"] == 4 and info["states"] <= 8 and len(buf) > 0


def test_factor_study_script_smoke(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parents[2] / "research" / "bc_factors.py"
    out = tmp_path / "rows.jsonl"
    subprocess.run([sys.executable, str(script), "--smoke", "--out", str(out)], check=True, capture_output=True)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["run"] for r in rows] == ["relative", "relative-dagger", "relative-dagger-safedagger"]
    assert rows[1]["dagger_rounds"] == 4 and rows[1]["dagger_demos"] > 0 and rows[0]["dagger_demos"] == 0
    assert all(0.0 <= r["success"] <= 1.0 and r["test_tasks"] == 10 for r in rows)
    # DAgger behind the safety filter, and each size evaluated with and without it.
    assert rows[2]["dagger_safety"] == 0.01 and rows[1]["dagger_safety"] == 0.0
    # The last also clones on tasks whose IKs start away from home (40 own + 20 spread).
    assert rows[2]["spread_tasks"] == 20 and rows[2]["ik_seed_spread"] == 1.0 and rows[1]["spread_tasks"] == 0
    assert sorted(rows[2]["per_size"]) == ["1", "2"]
    assert all(0.0 <= v["success_safety"] <= 1.0 and v["safety"] == 0.01 for v in rows[2]["per_size"].values())
    table = subprocess.run([sys.executable, str(script), "--table", str(out)], check=True, capture_output=True,
                           text=True).stdout
    assert len(table.strip().splitlines()) == 5 and "relative-dagger" in table


def test_recent_visited_states_come_from_the_end_of_the_episode():
    policy = armada.Policy.random(hidden=16, seed=1, features=["relative_target"])
    tasks = armada.generate_tasks(3, arms=1, seed=8)
    full = armada.run_episodes(policy, tasks, visited=600, threads=1)  # every state (deterministic rollouts)
    r = armada.run_episodes(policy, tasks, recent=3, recent_window=5, threads=1)
    for k in range(3):
        states, last = r["visited"][k], full["visited"][k][-5:]
        assert len(states) == min(3, len(full["visited"][k]))
        for q in states:  # each is one of the episode's last 5 states
            assert np.abs(last - q).reshape(len(last), -1).max(axis=1).min() == 0.0
    with pytest.raises(ValueError, match="recent_window"):
        armada.run_episodes(policy, tasks, recent=1, recent_window=0)


def _script(name: str):
    """The module of research/NAME.py."""
    from loader import load
    return load(f"research/{name}.py")


def test_failure_modes_script_accounts_for_every_episode():
    mod = _script("failure_modes")
    tasks = armada.generate_tasks(12, arms=2, seed=9)
    r = mod.failure_modes(armada.Policy.random(hidden=16, seed=3), tasks)  # a random policy collides
    assert r["tasks"] == 12 and abs(r["success"] + r["truncated"] + r["collided"] - 1.0) < 1e-9
    assert sum(r["collisions"].values()) == round(r["collided"] * 12) > 0
    with pytest.raises(ValueError, match="one team size"):
        mod.failure_modes(armada.Policy.random(hidden=16), armada.generate_tasks(4, arms=(1, 2), seed=1))


def test_team_filter_script_runs_and_records_its_options(tmp_path):
    import json
    mod = _script("team_filter")
    out = tmp_path / "rows.jsonl"
    mod.main(["--smoke", "--out", str(out)])
    row = json.loads(out.read_text())
    assert row["tasks"] == 8 and abs(row["success"] + row["collided"] + row["timed_out"] - 1.0) < 1e-9
    assert row["spec"] == armada.pretrained_spec().replace(temperature=0.0).to_dict()  # the shipped filter
    assert row["yields"] > 0  # these two-arm tasks make arms yield
    # Flags change the spec field by field.
    mod.main(["--smoke", "--safety-lead", "0", "--homing", "0", "--out", str(out)])
    row = json.loads(out.read_text().splitlines()[-1])
    assert row["spec"]["safety"]["lead"] == 0.0 and row["spec"]["homing"] == 0.0
    assert row["spec"]["safety"]["slide"] == 0.5
    gaussian = tmp_path / "gaussian.armadapl"
    armada.Policy.random(hidden=16).save(str(gaussian))
    with pytest.raises(ValueError, match="mixture"):
        mod.main(["--policy", str(gaussian), "--arms", "1", "--tasks", "1", "--temperature", "1"])


def test_trace_timeouts_script_describes_the_short_arms(tmp_path):
    import json
    mod = _script("trace_timeouts")
    out = tmp_path / "rows.jsonl"
    mod.main(["--smoke", "--spec", "ur5", "--safety-yield-distance", "0.05", "--out", str(out)])
    row = json.loads(out.read_text())
    # 60-step episodes of 4 arms: some time out, and each leaves at least one arm short.
    assert row["tasks"] == 12 and 0 < row["timed_out"] <= 12 and row["short_arms"] >= row["timed_out"]
    assert row["within_5cm"] <= row["within_10cm"] <= row["short_arms"] and row["spec"]["homing"] == 0.05
    assert row["spec"]["safety"]["yield_distance"] == 0.05
    # The per-arm record of one episode, by hand: arm 1 never arrives, arm 0 is at its target.
    T = 120
    error = np.stack([np.full(T, 0.01), np.linspace(0.3, 0.08, T)], axis=1)
    turn = np.zeros((T, 2))
    joints = np.zeros((T, 2, 6))
    joints[:, 1, 0] = np.linspace(0, 2.0, T)
    factor = np.ones((T, 2))
    factor[-50:, 1] = 0.0
    arms = mod.short_arms(joints, factor, error, turn, window=100)
    assert [a["arm"] for a in arms] == [1]
    assert abs(arms[0]["error"] - 0.08) < 1e-12 and abs(arms[0]["held"] - 0.5) < 1e-12
    assert abs(arms[0]["travel"] - 2.0 * 99 / 119) < 1e-9


def test_a_sampling_policy_draws_components_and_evaluates_reproducibly(tmp_path):
    from armada.evaluate import remote_chunk
    p = armada.Policy.random(hidden=16, mlp=[16], seed=1, components=3)
    tasks = armada.generate_tasks(12, arms=(2, 2), seed=3)
    det = armada.evaluate("policy", tasks, policy=p, progress=False, threads=1)
    assert p.temperature == 0
    p.set_sampling(1.0, 0)
    a = armada.evaluate("policy", tasks, policy=p, chunk=4, progress=False, threads=1)
    b = armada.evaluate("policy", tasks, policy=p, chunk=4, progress=False, threads=1)
    assert "sampled at T 1" in a.label and a.meta["spec"]["temperature"] == 1.0
    assert det.meta["spec"] == armada.PlannerSpec().to_dict()
    assert (a.records["steps"] != det.records["steps"]).any()  # the draws change the episodes
    np.testing.assert_array_equal(a.records["steps"], b.records["steps"])  # each chunk restarts at its seed
    # A Ray worker gets the policy's arrays and the spec, and draws the same (chunk 1: tasks 4-7, seed 4).
    sampled = armada.PlannerSpec(temperature=1.0)
    remote = remote_chunk("policy", p.arrays(), tasks, 0, sampled.to_dict(), np.arange(4, 8), 1, 16, 4)
    np.testing.assert_array_equal(remote["steps"], a.records["steps"][4:8])
    # ... and the homing radius too.
    homing = sampled.replace(homing=0.05)
    homed = armada.evaluate("policy", tasks, policy=p, chunk=4, progress=False, threads=1, spec=homing)
    assert "homing within 5 cm" in homed.label and homed.meta["spec"]["homing"] == 0.05
    remote = remote_chunk("policy", p.arrays(), tasks, 0, homing.to_dict(), np.arange(4, 8), 1, 16, 4)
    np.testing.assert_array_equal(remote["steps"], homed.records["steps"][4:8])
    with pytest.raises(ValueError, match="temperature"):
        p.set_sampling(-0.5)
    # The CLI samples only a mixture head.
    from armada import cli
    tasks.save(str(tmp_path / "t.tasks"))
    armada.Policy.random(hidden=8, mlp=[8]).save(str(tmp_path / "one.armadapl"))
    p.save(str(tmp_path / "mix.armadapl"))
    common = ["evaluate", "--tasks", str(tmp_path / "t.tasks"), "--quiet", "--threads", "1"]
    assert cli.main(common + ["--policy", str(tmp_path / "one.armadapl"), "--temperature", "1",
                              "--out", str(tmp_path / "e1")]) == 2
    assert cli.main(common + ["--policy", str(tmp_path / "mix.armadapl"), "--temperature", "1", "--chunk", "4",
                              "--out", str(tmp_path / "e2")]) == 0
    np.testing.assert_array_equal(armada.EvaluationResult.load(str(tmp_path / "e2")).records["steps"],
                                  a.records["steps"])


def test_team_gap_script_replays_the_expert_and_runs_the_policy_among_it(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parents[2] / "research" / "team_gap.py"
    out = tmp_path / "gap.jsonl"
    subprocess.run([sys.executable, str(script), "--arms", "2-3", "--tasks", "6", "--attempts", "1", "--out", str(out)],
                   check=True, capture_output=True)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["arms"] for r in rows] == [2, 3]
    for r in rows:
        # Replaying a demonstration that reached its targets reaches them again: the harness
        # steps the env exactly as the demonstration was recorded.
        assert r["demonstrated"] >= 1 and r["expert"] == 1.0 and r["expert_collided"] == 0.0
        assert 0.0 <= r["one"] <= 1.0 and 0.0 <= r["team"] <= 1.0
