"""The shipped policies: present, loadable without libtorch, described by their training record,
picked by team size, and better than the no-learning baseline on the team size they were
trained for."""

import numpy as np
import pytest

import armada
from armada.pretrained import DEFAULT, policy_for_arms, pretrained_info, pretrained_path


def test_shipped_policies_load_and_carry_their_training_record():
    names = armada.available_policies()
    assert DEFAULT in names and "ur5-1arm" in names
    for name in names:
        policy = armada.pretrained_policy(name)
        info = pretrained_info(name)
        assert policy.input_size == 107 and policy.output_size == 12 and policy.hidden == info["hidden"]
        for key in ("preset", "arms", "updates", "env_steps", "wall_time_h", "held_out_success", "machine"):
            assert key in info, f"{name}: training record lacks {key}"
    with pytest.raises(FileNotFoundError, match="available"):
        pretrained_path("no-such-policy")


def test_the_policy_for_a_team_size_is_the_nearest_trained_one():
    assert policy_for_arms(1) == "ur5-1arm"
    assert policy_for_arms(2) == "ur5-2arm" and policy_for_arms(6) == "ur5-2arm"


def test_the_one_arm_policy_beats_the_baseline_on_one_arm_tasks():
    tasks = armada.generate_tasks(60, arms=1, seed=4242)
    policy = armada.run_episodes(armada.pretrained_policy("ur5-1arm"), tasks)
    baseline = armada.run_episodes(armada.JacobianBaseline(), tasks)
    # Trained on the exact geometry (measured: 0.93 against the baseline's 0.72 on these tasks).
    assert policy["success_rate"] >= 0.85 and policy["success_rate"] > baseline["success_rate"]
    assert policy["collided"].mean() <= 0.1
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
