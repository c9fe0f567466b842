"""Other task samplers (issue 30, item 4): IK seeds spread away from home, tasks run backwards,
and the study that runs the planner on them."""

import numpy as np
import pytest

import armada


def test_spread_ik_seeds_give_valid_tasks_with_goals_farther_from_home():
    home = np.asarray(armada.ArmModel.ur5().home)
    own = armada.generate_tasks(12, arms=(2, 2), seed=9)
    options = armada.TaskSamplerOptions()
    assert options.ik_seed_spread == 0.0  # the original's: every IK from home
    zero = armada.generate_tasks(12, arms=(2, 2), seed=9, options=options)
    np.testing.assert_array_equal(zero.goal, own.goal)
    options.ik_seed_spread = np.pi
    spread = armada.generate_tasks(12, arms=(2, 2), seed=9, options=options)
    model = armada.ArmModel.ur5()
    assert all(model.within_limits(q) for q in spread.goal)
    for k, task in enumerate(spread):
        checker = armada.CollisionChecker(armada.Team(task.base_poses), "native")
        assert not checker.in_collision(task.start) and not checker.in_collision(task.goal), k
        np.testing.assert_allclose([model.ee_pose(q, b) for q, b in zip(task.goal, task.base_poses)],
                                   task.target_poses, atol=1e-9)
    assert np.abs(spread.goal - home).max(1).mean() > np.abs(own.goal - home).max(1).mean() + 0.5
    options.ik_seed_spread = -1.0
    with pytest.raises(ValueError, match="IK seed spread"):
        armada.generate_tasks(2, arms=(2, 2), seed=9, options=options)


def test_swapped_tasks_start_at_the_goal_and_reach_for_the_start():
    tasks = armada.generate_tasks(6, arms=(1, 3), seed=4)
    back = tasks.swapped()
    np.testing.assert_array_equal(back.start, tasks.goal)
    np.testing.assert_array_equal(back.goal, tasks.start)
    np.testing.assert_array_equal(back.goal_end, tasks.start)
    np.testing.assert_array_equal(back.base_poses, tasks.base_poses)
    model = armada.ArmModel.ur5()
    np.testing.assert_allclose(back.target_poses, [model.ee_pose(q, b) for q, b in zip(tasks.start, tasks.base_poses)],
                               atol=1e-12)
    # Run backwards twice, a task is itself again (targets to within FK's rounding).
    again = back.swapped()
    np.testing.assert_array_equal(again.start, tasks.start)
    np.testing.assert_allclose(again.target_poses, tasks.target_poses, atol=1e-9)
    env = armada.VecEnv(num_envs=2, tasks=back.select([0, 1]), threads=1, task_order="sequential")
    obs, info = env.reset(seed=0)
    assert not info["collided"].any()
    with pytest.raises(ValueError, match="static tasks"):
        armada.generate_tasks(2, arms=(1, 1), mode="dynamic", seed=1).swapped()


def test_the_sampler_study_runs_in_its_smoke_mode(tmp_path):
    from loader import load
    study = load("research/samplers.py")
    out = tmp_path / "rows.jsonl"
    assert study.main(["--smoke", "--out", str(out)]) == 0
    import json
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert {r["sampler"] for r in rows} == set(study.SAMPLERS)
    assert {r["planner"] for r in rows} == {"shipped", "network", "birrt"}
    by = {r["sampler"]: r["goal_from_home"] for r in rows}
    assert by["spread-pi"] > by["own"]
    with pytest.raises(ValueError, match="unknown sampler"):
        study.tasks_of("nope", 1, 1, 0)


def test_the_sampler_study_takes_another_policy_and_bc_factors_mixes_spread_tasks(tmp_path):
    from loader import load
    study = load("research/samplers.py")
    policy = tmp_path / "small.armadapl"
    armada.Policy.random(hidden=8, mlp=[8], seed=0, features=["relative_target"]).save(str(policy))
    out = tmp_path / "rows.jsonl"
    assert study.main(["--smoke", "--samplers", "own", "--planners", "network", "--policy", str(policy),
                       "--out", str(out)]) == 0
    import json
    (row,) = [json.loads(line) for line in out.read_text().splitlines()]
    assert row["policy"] == str(policy) and row["planner"] == "network"
    # The cloning study's spread tasks: spread evenly among the own ones, every kind kept.
    bc = load("research/bc_factors.py")
    own = armada.generate_tasks(6, arms=(1, 2), seed=1)
    spread = bc.spread_sampler_tasks(3, (1, 2), 2, 1.0)
    both = bc.interleave(own, spread)
    assert len(both) == 9
    home = np.asarray(armada.ArmModel.ur5().home)
    far = [float(np.abs(both[i].goal - home).max()) for i in range(9)]
    mine = {float(np.abs(own[i].goal - home).max()) for i in range(6)}
    kinds = ["own" if f in mine else "spread" for f in far]
    assert kinds.count("spread") == 3 and kinds[:3] == ["own", "spread", "own"]
