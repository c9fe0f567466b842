"""The shipped policies: present, loadable without libtorch, described by their training record,
picked by team size, and better than the no-learning baseline on the team size they were
trained for."""

import numpy as np
import pytest

import armada
from armada.pretrained import DEFAULT, policy_for_arms, pretrained_info, pretrained_path


def test_shipped_policies_load_and_carry_their_training_record():
    names = armada.available_policies()
    assert DEFAULT == "ur5" and DEFAULT in names
    for name in names:
        policy = armada.pretrained_policy(name)
        info = pretrained_info(name)
        assert policy.element_size == 107 and policy.hidden == info["hidden"]
        # A Gaussian head (mean and spread per joint), or a mixture's: a logit, means and spreads
        # per component.
        k = info.get("components", 1)
        assert policy.components == k and policy.output_size == (12 if k == 1 else 13 * k)
        assert policy.features == info.get("features", [])
        for key in ("preset", "arms", "updates", "env_steps", "wall_time_h", "held_out_success", "machine"):
            assert key in info, f"{name}: training record lacks {key}"
    with pytest.raises(FileNotFoundError, match="available"):
        pretrained_path("no-such-policy")


def test_the_policy_for_a_team_size_is_the_nearest_trained_one(monkeypatch):
    import armada.pretrained as pre
    # One policy for every team size is shipped.
    assert all(policy_for_arms(n) == "ur5" for n in (1, 2, 4, 10))
    # With several, the nearest range wins, a specialist before a general one that also holds
    # the size, and a size past every range goes to the nearest.
    records = {"general": [1, 4], "one": [1, 1], "big": [6, 8]}
    monkeypatch.setattr(pre, "available_policies", lambda: sorted(records))
    monkeypatch.setattr(pre, "pretrained_info", lambda name: {"arms": records[name]})
    assert [pre.policy_for_arms(n) for n in (1, 2, 4, 5, 6, 10)] == ["one", "general", "general", "big", "big",
                                                                      "big"]


def test_each_shipped_policy_names_how_it_runs():
    from armada.pretrained import describe_settings, pretrained_planner, pretrained_settings
    for name in armada.available_policies():
        settings = pretrained_settings(name)
        policy = armada.pretrained_policy(name)
        # A recorded temperature samples a mixture head; the policy comes set to it.
        assert policy.temperature == settings.get("temperature", 0.0)
        if policy.temperature > 0:
            assert policy.components > 1
        planner = pretrained_planner(name)
        if "safety" in settings:
            assert isinstance(planner, armada.Shielded)
            for key, value in settings["safety"].items():
                assert getattr(planner.safety.options, key) == value
            assert planner.label == name + describe_settings(name)
            planner = planner.planner
        if settings.get("homing", 0) > 0:
            assert isinstance(planner, armada.Homing) and planner.radius == settings["homing"]
            planner = planner.planner
        assert isinstance(planner, armada.Policy) and planner.temperature == policy.temperature
    # The default one: sampled at T 2, homing within 5 cm, behind the team filter.
    assert pretrained_settings()["temperature"] == 2.0 and pretrained_settings()["homing"] == 0.05
    assert pretrained_settings()["safety"] == {"clearance": 0.01, "lead": 2.0, "resolution": 0.05, "yield_step": 1.0,
                                               "yield_distance": 0.1, "slide": 0.5, "yield_progress": 0.005}


def test_a_record_with_a_filter_but_no_clearance_is_refused(monkeypatch):
    import armada.pretrained as pre
    monkeypatch.setattr(pre, "pretrained_info", lambda name: {"planner": {"safety": {"lead": 2.0}}})
    with pytest.raises(ValueError, match="clearance"):
        pre.pretrained_settings("ur5")


@pytest.mark.parametrize("arms,least", [(1, 0.95), (2, 0.9), (4, 0.8)])
def test_the_shipped_planner_beats_the_baseline(arms, least):
    from armada.pretrained import pretrained_planner
    tasks = armada.generate_tasks(60, arms=arms, seed=4242)
    policy = armada.run_episodes(pretrained_planner(), tasks)
    baseline = armada.run_episodes(armada.JacobianBaseline(), tasks)
    # Measured on these tasks: 1.00 against the baseline's 0.72 at 1 arm, 1.00 against 0.48 at 2
    # arms, 0.90 against 0.22 at 4 arms.
    assert policy["success_rate"] >= least and policy["success_rate"] > baseline["success_rate"]
    assert np.all(policy["steps"][policy["success"]] < 500)


def test_shipped_policies_drive_each_team_as_the_shipped_planner_does():
    from armada.pretrained import ShippedPolicies, pretrained_planner
    env = armada.VecEnv(num_envs=6, tasks=armada.generate_tasks(6, arms=(1, 3), seed=5), task_order="sequential")
    obs, _ = env.reset(seed=0)
    teams = (obs["length"] > 0).sum(axis=1)
    assert len(np.unique(teams)) > 1
    # One policy serves every team size, so its teams are decided in one call: the same draws and
    # the same filtered actions as the planner alone on the whole batch.
    shipped = ShippedPolicies(seed=3)
    expected = pretrained_planner(policy_for_arms(1), seed=3).act(obs)
    np.testing.assert_allclose(shipped.act(obs), expected, atol=1e-12)
    # reseed restarts the streams: the same observation gets the same draws again.
    shipped.reseed(3)
    np.testing.assert_allclose(shipped.act(obs), expected, atol=1e-12)
    # Without the recorded filter: the policy alone, sampling as recorded.
    raw = ShippedPolicies(safety=False, seed=3).act(obs)
    np.testing.assert_allclose(raw, armada.pretrained_policy(seed=3).act(obs), atol=1e-12)
    assert "safety filter" in ShippedPolicies().label and "safety filter" not in ShippedPolicies(safety=False).label


def test_shipped_policies_give_each_team_its_own_policy(monkeypatch):
    # With a policy per team size, each acts on its own teams (here two copies of ur5 that differ
    # in their records: "other" has no settings, so it is the network alone, deterministic).
    import armada.pretrained as pre
    from armada.pretrained import ShippedPolicies
    monkeypatch.setattr(pre, "policy_for_arms", lambda n: "ur5" if n == 1 else "other")
    real = pre.pretrained_policy

    def fake(name=None, num_arms=None, seed=0):
        policy = real("ur5", seed=seed)
        if name == "other":
            policy.set_sampling(0.0, 0)
        return policy
    monkeypatch.setattr(pre, "pretrained_policy", fake)
    real_info = pre.pretrained_info
    monkeypatch.setattr(pre, "pretrained_info", lambda name: real_info("ur5") if name == "ur5" else {})
    env = armada.VecEnv(num_envs=6, tasks=armada.generate_tasks(6, arms=(1, 3), seed=5), task_order="sequential")
    obs, _ = env.reset(seed=0)
    teams = (obs["length"] > 0).sum(axis=1)
    actions = ShippedPolicies(safety=False).act(obs)
    deterministic = real("ur5")
    deterministic.set_sampling(0.0, 0)
    for e in np.flatnonzero(teams > 1):
        one = deterministic.act({"sequence": obs["sequence"][e:e + 1], "length": obs["length"][e:e + 1]})
        np.testing.assert_allclose(actions[e], one[0], atol=1e-12)


class _Constant:
    def act(self, observation):
        return np.full(np.asarray(observation["length"]).shape + (6,), 0.3)


def test_homing_gives_the_arms_near_their_targets_the_baselines_step():
    env = armada.VecEnv(num_envs=8, tasks=armada.generate_tasks(8, arms=(2, 3), seed=9), task_order="sequential")
    obs, _ = env.reset(seed=0)
    seq, length = obs["sequence"], obs["length"]
    own = np.take_along_axis(seq, np.maximum(length - 1, 0)[..., None, None].repeat(107, -1), axis=2)[:, :, 0]
    error = np.linalg.norm(own[..., 19:22] - own[..., 33:36], axis=-1)  # end effector - target
    radius = float(np.median(error[length > 0]))  # about half the arms home
    homing = armada.Homing(_Constant(), radius)
    out = homing.act(obs)
    baseline = armada.JacobianBaseline().act(obs)
    near = (length > 0) & (error < radius)
    assert 0 < near.sum() < (length > 0).sum() and homing.homed == near.sum()
    np.testing.assert_array_equal(out[near], baseline[near])
    np.testing.assert_array_equal(out[~near], 0.3)
    # One PettingZoo agent's observation, and bad radii.
    e, a = np.argwhere(near)[0]
    one = homing.act({"sequence": seq[e, a], "length": length[e, a:a + 1]})
    np.testing.assert_array_equal(one, baseline[e, a])
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="radius"):
            armada.Homing(_Constant(), bad)
    with pytest.raises(TypeError):
        armada.Homing(object())


def test_evaluate_runs_the_shipped_planner_by_default():
    from armada.pretrained import pretrained_settings
    tasks = armada.generate_tasks(24, arms=(2, 3), seed=77)
    shipped = armada.evaluate("policy", tasks, threads=1, progress=False)
    assert "shipped ur5" in shipped.label and "homing within 5 cm" in shipped.label
    assert shipped.meta["shipped"] == {"ur5": pretrained_settings()}
    # The same as the shipped file run by hand with the record's settings.
    settings = pretrained_settings()
    policy = armada.Policy.load(str(pretrained_path()))
    policy.set_sampling(settings["temperature"], 0)
    s = settings["safety"]
    by_hand = armada.evaluate("policy", tasks, policy=policy, threads=1, progress=False, safety=s["clearance"],
                              safety_lead=s["lead"], safety_resolution=s["resolution"], safety_yield=s["yield_step"],
                              safety_slide=s["slide"], safety_yield_progress=s["yield_progress"],
                              safety_yield_distance=s["yield_distance"],
                              homing=settings["homing"])
    for key in ("success", "collided", "truncated", "steps"):
        np.testing.assert_array_equal(shipped.records[key], by_hand.records[key])
    assert by_hand.meta["homing"] == 0.05 and by_hand.meta["safety_yield_progress"] == 0.005
    assert by_hand.meta["safety_yield_distance"] == 0.1 and "safety_yield_distance" not in armada.evaluate(
        "policy", tasks.select(np.arange(2)), policy=policy, threads=1, progress=False, safety=0.01).meta
    # Homing is the policy's: the shipped policies home as recorded, the baseline is refused it.
    for kwargs in ({"homing": 0.05}, {"homing": 0.05, "planner": "baseline", "policy": policy},
                   {"homing": -1.0, "policy": policy}):
        with pytest.raises(ValueError, match="homing"):
            armada.evaluate(kwargs.pop("planner", "policy"), tasks, threads=1, progress=False, **kwargs)
