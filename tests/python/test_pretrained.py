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
        assert policy.element_size == 107 and policy.output_size == 12 and policy.hidden == info["hidden"]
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


@pytest.mark.parametrize("arms,least", [(1, 0.9), (2, 0.8)])
def test_the_shipped_policy_beats_the_baseline(arms, least):
    tasks = armada.generate_tasks(60, arms=arms, seed=4242)
    policy = armada.run_episodes(armada.pretrained_policy(), tasks)
    baseline = armada.run_episodes(armada.JacobianBaseline(), tasks)
    # Measured on these tasks: 0.97 against the baseline's 0.72 at 1 arm, 0.90 against 0.48 at 2 arms.
    assert policy["success_rate"] >= least and policy["success_rate"] > baseline["success_rate"]
    assert np.all(policy["steps"][policy["success"]] < 500)


def test_shipped_policies_drive_each_team_with_its_nearest_policy():
    from armada.pretrained import ShippedPolicies
    env = armada.VecEnv(num_envs=6, tasks=armada.generate_tasks(6, arms=(1, 3), seed=5), task_order="sequential")
    obs, _ = env.reset(seed=0)
    actions = ShippedPolicies().act(obs)
    teams = (obs["length"] > 0).sum(axis=1)
    for e in range(6):
        one = armada.pretrained_policy(policy_for_arms(int(teams[e]))).act(
            {"sequence": obs["sequence"][e:e + 1], "length": obs["length"][e:e + 1]})
        np.testing.assert_allclose(actions[e], one[0], atol=1e-12)
