"""The deadlock watch (armada.deadlocks): held arms, their nearness, and what evaluations report."""

import numpy as np
import pytest

import armada
from armada.deadlocks import DeadlockWatch, _chain_distance
from armada.evaluate import EvaluationResult


class Still:
    """A planner whose arms never move."""

    def act(self, obs):
        return np.zeros(np.shape(obs["length"]) + (6,), np.float32)


@pytest.fixture(scope="module")
def pairs():
    return armada.generate_tasks(6, arms=(2, 2), seed=11)


def test_chain_distance_is_the_polylines_nearest_points():
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 300)[:, None]
    for _ in range(50):
        a, b = rng.normal(size=(4, 3)), rng.normal(size=(3, 3))
        a[2] = a[1]  # a zero-length segment
        pa = np.concatenate([a[i] + (a[i + 1] - a[i]) * s for i in range(3)])
        pb = np.concatenate([b[i] + (b[i + 1] - b[i]) * s for i in range(2)])
        brute = np.sqrt(((pa[:, None] - pb[None]) ** 2).sum(-1)).min()
        assert brute - 0.02 <= _chain_distance(a, b) <= brute + 1e-12
    line = np.array([[0.0, 0, 0], [1, 0, 0]])
    assert _chain_distance(line, line + [0.5, 0.3, 0]) == pytest.approx(0.3)


def test_arms_that_hold_still_near_each_other_stand_in_a_deadlock_after_hold_steps(pairs):
    env = armada.VecEnv(num_envs=len(pairs), tasks=pairs, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    every = DeadlockWatch(len(pairs), hold=5, near=100.0)   # every pair of held arms is near
    none = DeadlockWatch(len(pairs), hold=5, near=1e-9)     # no pair is
    for step in range(1, 8):
        obs, _, term, trunc, info = env.step(Still().act(obs))
        assert not (term | trunc).any()
        every.update(obs, info)
        none.update(obs, info)
        assert (every.standing == (step >= 5)).all()
        assert (every.steps == max(0, step - 4)).all()
        assert not none.standing.any() and (none.steps == 0).all()
        assert (none.held == (step >= 5)).all()
    assert every.end(0) == (3, True, True)
    assert every.steps[0] == 0 and not every.standing[0] and every.steps[1] == 3
    # An env whose observation starts an episode is left out, and its arms' counts restart.
    every.update(obs, info, skip=np.arange(len(pairs)) == 1)
    assert not every.standing[1] and every.standing[2]


def test_moving_arms_are_not_held(pairs):
    env = armada.VecEnv(num_envs=len(pairs), tasks=pairs, threads=1, task_order="sequential")
    obs, _ = env.reset(seed=0)
    watch = DeadlockWatch(len(pairs), hold=1, near=100.0)
    planner = armada.JacobianBaseline()
    for _ in range(3):
        obs, _, term, trunc, info = env.step(planner.act(obs))
        watch.update(obs, info, skip=term | trunc)
        assert not watch.held.any() and (watch.steps == 0).all()


def test_run_episodes_reports_deadlocks_per_task(pairs):
    still = armada.run_episodes(Still(), pairs, num_envs=3)
    assert still["truncated"].all() and still["held_at_end"].all()
    # Held from the first step to the 500th: a deadlock stands from step 20 on where the arms are near.
    assert set(still["deadlock_steps"]) <= {0, 481}
    assert (still["deadlock_at_end"] == (still["deadlock_steps"] == 481)).all()
    moving = armada.run_episodes(armada.JacobianBaseline(), armada.generate_tasks(4, arms=(1, 1), seed=3), num_envs=2)
    assert (moving["deadlock_steps"] == 0).all() and not moving["deadlock_at_end"].any()


def test_evaluation_results_keep_the_deadlock_columns(tmp_path, pairs):
    result = armada.evaluate(Still(), pairs, threads=1, progress=False, chunk=4)
    stats = result.by_arms()[2]
    assert stats["held_at_end"] == 1.0
    assert stats["deadlock_at_end"] == pytest.approx(result.records["deadlock_at_end"].mean())
    result.save(tmp_path / "r")
    back = EvaluationResult.load(tmp_path / "r")
    for name in ("deadlock_steps", "deadlock_at_end", "held_at_end"):
        np.testing.assert_array_equal(back.records[name], result.records[name])
    kept = ("deadlocked", "deadlock_at_end", "held_at_end", "success", "truncated")
    assert {k: back.by_arms()[2][k] for k in kept} == {k: stats[k] for k in kept}
    # A results.csv written before the columns existed still loads, without them.
    lines = (tmp_path / "r" / "results.csv").read_text().splitlines()
    (tmp_path / "r" / "results.csv").write_text("\n".join(",".join(x.split(",")[:9]) for x in lines) + "\n")
    old = EvaluationResult.load(tmp_path / "r")
    assert "deadlock_steps" not in old.records and "deadlocked" not in old.by_arms()[2]


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="hold"):
        DeadlockWatch(4, hold=0)
    with pytest.raises(ValueError, match="stopped"):
        DeadlockWatch(4, near=-1.0)
    watch = DeadlockWatch(2)
    with pytest.raises(ValueError, match="sequences"):
        watch.update({"sequence": np.zeros((3, 2, 2, 107), np.float32), "length": np.ones((3, 2), int)},
                     {"reached": np.zeros((3, 2), bool)})
