"""Escaping (armada.Escape): a stalled arm takes the Jacobian baseline's step for a while, from its
own observations, and the planner spec builds it."""

import numpy as np
import pytest

import armada
from armada.escape import forget


class Still:
    """A planner whose arms never move."""

    def act(self, obs):
        return np.zeros(np.shape(obs["length"]) + (6,))


@pytest.fixture(scope="module")
def tasks():
    return armada.generate_tasks(4, arms=(2, 2), seed=21)


def test_a_stalled_arm_takes_the_baseline_step_for_its_spell_then_is_watched_afresh():
    # One arm per env (the baseline's step ignores neighbours), a slow step (no arm arrives).
    tasks = armada.generate_tasks(4, arms=(1, 1), seed=21)
    env = armada.VecEnv(num_envs=len(tasks), tasks=tasks, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    baseline = armada.JacobianBaseline(gain=0.5)
    escape = armada.Escape(Still(), window=5, progress=0.02, steps=3, baseline=baseline)
    replaced = []
    for _ in range(16):
        actions = escape.act(obs)
        jacobian = baseline.act(obs)
        on = np.abs(actions).max(-1) > 0
        np.testing.assert_array_equal(actions[on], jacobian[on])
        assert (actions[~on] == 0).all()
        replaced.append(on)
        obs, _, term, trunc, _ = env.step(actions)
        assert not (term | trunc).any()
    replaced = np.array(replaced)  # (calls, E, A)
    # Held for 5 steps, the 6th call sees a whole window without progress: 3 calls of the
    # baseline's step. Then the arm is watched afresh: at least 5 calls before another spell.
    assert not replaced[:5].any() and replaced[5:8].all() and not replaced[8:10].any()
    starts = replaced[1:] & ~replaced[:-1]
    assert escape.escapes == int(starts.sum()) and escape.escaped == int(replaced.sum())
    # The spell moved each arm toward its target, so the next stall is once it holds still
    # again for a whole window: the window that starts after the spell's last step.
    assert replaced[13].all() and escape.escapes == 2 * replaced[0].size


def test_an_arm_that_makes_progress_is_left_to_its_planner(tasks):
    env = armada.VecEnv(num_envs=len(tasks), tasks=tasks, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    baseline = armada.JacobianBaseline()
    escape = armada.Escape(baseline, window=5, progress=1e-3, steps=3)
    for _ in range(12):
        actions = escape.act(obs)
        np.testing.assert_array_equal(actions, baseline.act(obs))
        obs, _, term, trunc, _ = env.step(actions)
    assert escape.escapes == 0


def test_a_new_task_or_forget_starts_every_arm_afresh(tasks):
    env = armada.VecEnv(num_envs=2, tasks=tasks, threads=1, task_order="sequential")
    other = armada.VecEnv(num_envs=2, tasks=tasks.select([2, 3]), threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    fresh, _ = other.reset(seed=0)
    escape = armada.Escape(Still(), window=4, progress=0.02, steps=2)
    for _ in range(4):
        escape.act(obs)
        obs = env.step(np.zeros((2, 2, 6)))[0]
    assert escape.escapes == 0
    # Other tasks (other targets and bases): their arms are new and are not escaping yet.
    assert not np.abs(escape.act(fresh)).any() and escape.escapes == 0
    for _ in range(4):
        escape.act(obs)
    forget(armada.Shielded(escape, 0.01))
    assert not np.abs(escape.act(obs)).any()
    assert escape.escapes == 0


def test_an_arm_at_its_target_never_escapes():
    ts = armada.generate_tasks(1, arms=(2, 2), seed=5)
    start = ts.start.copy()
    start[0] = ts.goal[0]  # arm 0 starts at its goal, arm 1 does not
    task = armada.TaskSet(ts.arm_counts, ts.speed, ts.difficulty, ts.base_poses, start, ts.goal, ts.goal_end,
                          ts.target_poses, ts.dynamic)
    env = armada.VecEnv(num_envs=1, tasks=task, threads=1)
    obs, info = env.reset(seed=0)
    assert not info["collided"].any()
    escape = armada.Escape(Still(), window=2, progress=0.02, steps=50)
    for _ in range(6):
        actions = escape.act(obs)
        obs, _, term, trunc, info = env.step(np.zeros_like(actions))
        assert info["reached"][0, 0] and not (term | trunc).any()
        assert not np.abs(actions[0, 0]).any()
    assert np.abs(actions[0, 1]).any() and escape.escapes == 1


def test_the_spec_builds_escape_between_homing_and_the_filter(tmp_path):
    policy = armada.Policy.random(hidden=16, mlp=[16], seed=1)
    spec = armada.PlannerSpec(homing=0.05, escape=40, escape_progress=0.03, escape_steps=10, escape_step=0.5,
                              safety={})
    planner = spec.build(policy)
    assert isinstance(planner, armada.Shielded) and isinstance(planner.planner, armada.Escape)
    assert isinstance(planner.planner.planner, armada.Homing)
    escape = planner.planner
    assert (escape.window, escape.progress, escape.steps, escape.step) == (40, 0.03, 10, 0.5)
    assert escape.baseline.options.max_step == 0.5
    assert ", escaping for 10 steps at 0.5 rad after 40 without 3 cm of progress" in spec.label()
    assert "rad" not in armada.Escape.describe(50, 0.02, 25)  # the default step goes unnamed
    assert armada.PlannerSpec.from_dict(spec.to_dict()) == spec
    assert armada.PlannerSpec.from_dict({"homing": 0.05}).escape == 0  # records from before it
    assert not isinstance(armada.PlannerSpec(homing=0.05).build(policy), armada.Escape)
    import argparse
    parser = argparse.ArgumentParser()
    armada.PlannerSpec.add_arguments(parser)
    got = armada.PlannerSpec.from_arguments(parser.parse_args(["--spec", "none", "--escape", "30"]))
    assert got.escape == 30 and got.escape_steps == 25
    got = armada.PlannerSpec.from_arguments(parser.parse_args(["--escape-step", "0.5", "--escape-progress", "0.01",
                                                               "--escape-steps", "10"]))
    assert (got.escape_step, got.escape_progress, got.escape_steps) == (0.5, 0.01, 10)
    for bad, match in (({"escape": 2.5}, "whole number"), ({"escape": -1}, "escape >= 0"),
                       ({"escape_steps": 0}, "whole number of steps >= 1"), ({"escape_progress": 0}, "> 0 m"),
                       ({"escape_step": 0}, "escape_step > 0 rad")):
        with pytest.raises(ValueError, match=match):
            armada.PlannerSpec.from_dict(bad)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="window and steps"):
        armada.Escape(Still(), window=0)
    with pytest.raises(ValueError, match="progress"):
        armada.Escape(Still(), progress=float("nan"))
    with pytest.raises(ValueError, match="step > 0"):
        armada.Escape(Still(), step=0.0)
    with pytest.raises(TypeError):
        armada.Escape(object())
    with pytest.raises(TypeError, match="wraps no planner"):
        armada.Escape(None).act({"sequence": np.zeros((1, 1, 1, 107)), "length": np.ones((1, 1), int)})
    with pytest.raises(ValueError, match="sequences"):
        armada.Escape(None).apply({"sequence": np.zeros((2, 1, 1, 107)), "length": np.ones((2, 1), int)},
                                  np.zeros((3, 1, 6)))


def test_the_escape_study_runs_in_its_smoke_mode(tmp_path, capsys):
    from loader import load
    study = load("research/escape.py")
    out = tmp_path / "rows.jsonl"
    assert study.main(["--smoke", "--out", str(out)]) == 0
    import json
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["window"] for r in rows] == [0, 10] and all(0 <= r["success"] <= 1 for r in rows)
    assert [r["retreat"] for r in rows] == [0.0, 0.5]
    assert rows[0]["escapes"] == 0 and rows[0]["tasks"] == 4


def test_a_held_escaping_arm_retreats_toward_home_and_a_moving_one_does_not():
    tasks = armada.generate_tasks(2, arms=(1, 1), seed=21)
    env = armada.VecEnv(num_envs=2, tasks=tasks, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    home = np.asarray(armada.ArmModel.ur5().home)
    escape = armada.Escape(Still(), window=3, progress=0.02, steps=2, retreat=0.5)
    plain = armada.Escape(Still(), window=3, progress=0.02, steps=2)
    joints = armada.envs.OBSERVATION_LAYOUT["joints"]
    for call in range(5):
        actions, straight = escape.act(obs), plain.act(obs)
        on = np.abs(straight).max(-1) > 0
        q = armada.envs.own_elements(obs["sequence"], obs["length"])[..., joints:joints + 6].astype(float)
        d = (home - q + np.pi) % (2 * np.pi) - np.pi
        # Every action so far was held (zeros): each escaping arm steps toward home, its largest
        # joint step 0.5 rad (or the whole way when nearer), the same direction as home - q.
        for e, a in zip(*np.nonzero(on)):
            want = d[e, a] * min(1.0, 0.5 / np.abs(d[e, a]).max())
            np.testing.assert_allclose(actions[e, a], want, atol=1e-6)
        assert (actions[~on] == 0).all()
        obs = env.step(np.zeros_like(actions))[0]
    assert escape.escapes == plain.escapes > 0 and escape.retreats == escape.escaped == plain.escaped
    # An arm that moved at its last step is not held: it takes the straight step.
    moved = armada.Escape(Still(), window=1, progress=0.02, steps=5, retreat=0.5)
    obs, _ = env.reset(seed=0)
    moved.act(obs)
    obs = env.step(np.full((2, 1, 6), 0.05))[0]
    actions = moved.act(obs)
    jacobian = armada.JacobianBaseline().act(obs)
    assert moved.escapes == 2 and moved.retreats == 0
    np.testing.assert_allclose(actions, jacobian, atol=1e-12)


def test_the_spec_carries_the_retreat():
    policy = armada.Policy.random(hidden=16, mlp=[16], seed=1)
    spec = armada.PlannerSpec(escape=50, escape_retreat=0.5)
    escape = spec.build(policy)
    assert isinstance(escape, armada.Escape) and escape.retreat == 0.5
    assert spec.label().endswith(", held arms retreating 0.5 rad")
    assert armada.PlannerSpec.from_dict(spec.to_dict()) == spec
    assert armada.PlannerSpec.from_dict({"escape": 50}).escape_retreat == 0  # records from before it
    assert spec.replace(escape_retreat=0.25).escape_retreat == 0.25
    import argparse
    parser = argparse.ArgumentParser()
    armada.PlannerSpec.add_arguments(parser)
    got = armada.PlannerSpec.from_arguments(parser.parse_args(["--spec", "none", "--escape", "30",
                                                               "--escape-retreat", "0.3"]))
    assert (got.escape, got.escape_retreat) == (30, 0.3)
    with pytest.raises(ValueError, match="escape_retreat >= 0"):
        armada.PlannerSpec(escape_retreat=-0.1)
    with pytest.raises(ValueError, match="retreat >= 0"):
        armada.Escape(Still(), retreat=float("nan"))
    with pytest.raises(ValueError, match="home configuration"):
        armada.Escape(Still(), retreat=0.5, home=[0.0] * 5)
