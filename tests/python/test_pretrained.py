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
    from armada.pretrained import pretrained_planner, pretrained_spec
    for name in armada.available_policies():
        spec = pretrained_spec(name)
        policy = armada.pretrained_policy(name)
        # A recorded temperature samples a mixture head; the policy comes set to it.
        assert policy.temperature == spec.temperature
        if policy.temperature > 0:
            assert policy.components > 1
        planner = pretrained_planner(name)
        assert planner.label == name + spec.label()
        if spec.safety is not None:
            assert isinstance(planner, armada.Shielded) and planner.safety.options == spec.safety
            planner = planner.planner
        if spec.escape > 0:
            assert isinstance(planner, armada.Escape) and planner.window == spec.escape
            planner = planner.planner
        if spec.homing > 0:
            assert isinstance(planner, armada.Homing) and planner.radius == spec.homing
            planner = planner.planner
        assert isinstance(planner, armada.Policy) and planner.temperature == policy.temperature
        # The record stores the whole spec, every filter option written out.
        assert pretrained_info(name)["planner"] == spec.to_dict()
    # The default one: sampled at T 2, homing within 5 cm, behind the team filter.
    spec = pretrained_spec()
    assert spec.temperature == 2.0 and spec.homing == 0.05
    changed = {k: v for k, v in spec.safety.to_dict().items() if v != armada._core.SafetyFilterOptions.defaults()[k]}
    assert changed == {"lead": 2.0, "resolution": 0.05, "yield_step": 1.0, "yield_distance": 0.1, "slide": 0.5,
                       "yield_progress": 0.005, "substeps": 12}
    # The filter checks the env's own step: its control's values are the env's.
    config = armada.envs.load_env_config()
    assert (spec.safety.substeps, spec.safety.kp, spec.safety.substep_dt, spec.safety.action_limit) == (
        config.substeps, config.kp, config.substep_dt, config.action_limit)
    assert spec.safety.clearance == 0.01


def test_a_record_with_a_bad_spec_is_refused(monkeypatch):
    import armada.pretrained as pre
    for planner, match in (({"safety": {"lead": -2.0}}, "lead"), ({"safety": {"lead2": 2.0}}, "lead2"),
                           ({"homing": "far"}, "homing"), ({"tmperature": 2.0}, "tmperature")):
        monkeypatch.setattr(pre, "pretrained_info", lambda name: {"planner": planner})
        with pytest.raises(ValueError, match=match):
            pre.pretrained_spec("ur5")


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
    # Another spec instead of the recorded one: here the policy alone, sampling as recorded.
    alone = armada.PlannerSpec(temperature=2.0)
    raw = ShippedPolicies(spec=alone, seed=3).act(obs)
    np.testing.assert_allclose(raw, armada.pretrained_policy(seed=3).act(obs), atol=1e-12)
    assert "safety filter" in ShippedPolicies().label and "safety filter" not in ShippedPolicies(spec=alone).label


def test_shipped_policies_give_each_team_its_own_policy(monkeypatch):
    # With a policy per team size, each acts on its own teams, as its record says (here two copies
    # of ur5 that differ in their records: "other" has no spec, so it is the network alone,
    # deterministic).
    import armada.pretrained as pre
    from armada.pretrained import ShippedPolicies
    monkeypatch.setattr(pre, "policy_for_arms", lambda n: "ur5" if n == 1 else "other")
    real_path = pre.pretrained_path
    monkeypatch.setattr(pre, "pretrained_path", lambda name="ur5": real_path("ur5"))
    real_info = pre.pretrained_info
    monkeypatch.setattr(pre, "pretrained_info", lambda name: real_info("ur5") if name == "ur5" else {})
    env = armada.VecEnv(num_envs=6, tasks=armada.generate_tasks(6, arms=(1, 3), seed=5), task_order="sequential")
    obs, _ = env.reset(seed=0)
    teams = (obs["length"] > 0).sum(axis=1)
    shipped = ShippedPolicies()
    actions = shipped.act(obs)
    deterministic = armada.Policy.load(str(real_path("ur5")))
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
    from armada.pretrained import pretrained_spec
    tasks = armada.generate_tasks(24, arms=(2, 3), seed=77)
    shipped = armada.evaluate("policy", tasks, threads=1, progress=False)
    assert "shipped ur5" in shipped.label and "homing within 5 cm" in shipped.label
    assert shipped.meta["shipped"] == {"ur5": pretrained_spec().to_dict()} and "spec" not in shipped.meta
    # The same as the shipped file run by hand with the record's spec, given whole.
    by_hand = armada.evaluate("policy", tasks, policy=str(pretrained_path()), threads=1, progress=False,
                              spec=pretrained_spec())
    for key in ("success", "collided", "truncated", "steps"):
        np.testing.assert_array_equal(shipped.records[key], by_hand.records[key])
    assert by_hand.meta["spec"] == pretrained_spec().to_dict()
    # Its dict does as well; a spec with the shipped policies replaces their records'.
    as_dict = armada.evaluate("policy", tasks, policy=str(pretrained_path()), threads=1, progress=False,
                              spec=pretrained_spec().to_dict())
    np.testing.assert_array_equal(as_dict.records["steps"], by_hand.records["steps"])
    alone = armada.evaluate("policy", tasks.select(np.arange(4)), threads=1, progress=False, spec=armada.PlannerSpec())
    assert "homing" not in alone.label and alone.meta["shipped"]["ur5"] == armada.PlannerSpec().to_dict()
    # A temperature takes a mixture head; bad specs are refused before anything runs.
    with pytest.raises(ValueError, match="mixture"):
        armada.evaluate("baseline", tasks, threads=1, progress=False, spec=armada.PlannerSpec(temperature=1.0))
    for bad in ({"homing": -1.0}, {"safety": {"clearance": -1}}, {"temperature": float("nan")}, {"radius": 1.0}):
        with pytest.raises(ValueError):
            armada.evaluate("policy", tasks, threads=1, progress=False, spec=bad)
