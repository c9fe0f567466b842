"""The BiRRT expert, path -> action conversion, demonstration sets and the replanning baseline."""

import json

import numpy as np
import pytest

import armada
from armada import cli


@pytest.fixture(scope="module")
def blocked():
    """3-arm tasks whose straight edge collides (the trees must grow)."""
    ts = armada.generate_tasks(60, arms=3, seed=8)
    keep = [i for i in range(len(ts))
            if armada.CollisionChecker(armada.Team(ts[i].base_poses)).motion_in_collision(ts[i].start, ts[i].goal)]
    return ts.select(keep[:5])


@pytest.mark.parametrize("backend", armada.available_planner_backends())
def test_birrt_paths_are_exact_and_collision_free(blocked, backend):
    assert set(armada.available_planner_backends()) == {"native", "ompl"}
    solved = 0
    for t in blocked:
        planner = armada.BiRRT(armada.Team(t.base_poses), backend=backend, max_iterations=4000, resolution=0.05, seed=1)
        r = planner.plan(t.start, t.goal)
        if not r.success:
            assert r.status == "iteration limit"
            continue
        solved += 1
        assert r.path.shape[1:] == (3, 6) and len(r.path) >= 3
        assert np.array_equal(r.path[0], t.start) and np.array_equal(r.path[-1], t.goal)
        checker = armada.CollisionChecker(armada.Team(t.base_poses))
        assert not any(checker.motion_in_collision(a, b, 0.05) for a, b in zip(r.path[:-1], r.path[1:]))
        assert r.iterations > 0 and r.collision_checks > 0 and r.time > 0 and r.path_length > 0
    assert solved >= 4


def test_shortcutting_is_optional_and_reports_both_lengths(blocked):
    t = blocked[0]
    r = armada.BiRRT(armada.Team(t.base_poses), shortcut=True, range=0.3, seed=2).plan(t.start, t.goal)
    assert r.success and r.path_length <= r.raw_path_length + 1e-12
    plain = armada.BiRRT(armada.Team(t.base_poses), range=0.3, seed=2).plan(t.start, t.goal)
    assert plain.path_length == plain.raw_path_length


def test_planner_input_errors(blocked):
    t = blocked[0]
    planner = armada.BiRRT(armada.Team(t.base_poses))
    with pytest.raises(ValueError, match=r"\(3, 6\)"):
        planner.plan(t.start[:2], t.goal)
    bad = t.goal.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        planner.plan(t.start, bad)
    with pytest.raises(ValueError, match="backend"):
        armada.BiRRT(armada.Team(t.base_poses), backend="prm")


def test_path_to_actions_executes_through_the_env(blocked):
    # The env's first-order dynamics leave the planned straight segments a little; under the
    # exact geometry the planner passes closer to contact than the capsules allowed, so an
    # executed plan may touch (record_demonstrations replans those at a finer tolerance).
    executed, planned = 0, 0
    for i, t in enumerate(blocked):
        r = armada.BiRRT(armada.Team(t.base_poses), seed=3).plan(t.start, t.goal)
        if not r.success:
            continue
        planned += 1
        actions = armada.path_to_actions(r.path, angle_tolerance=0.01, max_step=0.5)
        assert actions.shape[1:] == (3, 6) and np.abs(actions).max() <= 0.5 + 1e-12
        env = armada.MultiArmEnv(tasks=blocked.select([i]))
        env.reset(seed=0)
        for a in actions:
            _, _, term, trunc, info = env.step(a.reshape(-1))
            if term or trunc:
                break
        executed += bool(info["success"])
    assert planned >= 4 and executed >= planned - 1, (executed, planned)


def test_plan_experts_reaches_the_targets_and_round_trips(tmp_path):
    ts = armada.generate_tasks(40, arms=(1, 4), seed=4)
    experts = armada.plan_experts(ts, threads=2)
    assert len(experts) == 40
    ok = experts.success
    assert ok.mean() > 0.85 and experts.reached[ok].all() and not experts.collided[ok].any()
    again = armada.plan_experts(ts, indices=np.arange(10, 20), threads=1)
    for k in range(10, 20):
        np.testing.assert_array_equal(again.path(k), experts.path(k))
    path = tmp_path / "x.experts"
    experts.save(str(path))
    back = armada.ExpertSet.load(str(path))
    assert np.array_equal(back.waypoints, experts.waypoints) and np.array_equal(back.steps, experts.steps)
    k = int(np.flatnonzero(ok)[0])
    assert back.actions(k).shape[1:] == (ts.arm_counts[k], 6)
    summary = experts.summary()
    assert set(summary) == {1, 2, 3, 4} and all(s["execution_rate"] == 1.0 for s in summary.values())
    (tmp_path / "junk.experts").write_bytes(b"not an archive")
    with pytest.raises(ValueError):
        armada.ExpertSet.load(str(tmp_path / "junk.experts"))


def test_clearance_keeps_a_gap_between_arms_and_falls_back_where_it_cannot(blocked):
    """A planner with a clearance calls ends with arms closer than it invalid and keeps the gap
    along its paths; the expert plans such tasks without it, so nothing it solved is lost."""
    statuses = []
    for t in blocked:
        team = armada.Team(t.base_poses)
        r = armada.BiRRT(team, clearance=0.2, seed=1).plan(t.start, t.goal)
        statuses.append(r.status)
        if r.success:
            gap = armada.CollisionChecker(team, clearance=0.2)
            assert gap.backend == "clearance"
            assert not any(gap.motion_in_collision(a, b) for a, b in zip(r.path[:-1], r.path[1:]))
    assert {"invalid start", "invalid goal"} & set(statuses)
    ts = armada.generate_tasks(30, arms=(2, 4), seed=12)
    plain = armada.plan_experts(ts, threads=2, shortcut=True)
    clear = armada.plan_experts(ts, threads=2, shortcut=True, clearance=0.05)
    assert clear.meta["clearance"] == 0.05 and plain.meta["clearance"] == 0.0
    np.testing.assert_array_equal(clear.success, plain.success)
    assert clear.reached[clear.success].all()
    opts = armada._core.BiRRTOptions()
    opts.clearance = 0.05
    raw = armada._core.plan_experts(ts.to_source(), np.arange(len(ts), dtype=np.uint64), birrt=opts, threads=2)
    assert 0 < raw["cleared"].sum() < raw["success"].sum()
    with pytest.raises(ValueError, match="clearance"):
        armada.plan_experts(ts, clearance=-0.01)
    with pytest.raises(ValueError, match="clearance"):
        armada.BiRRT(armada.Team(ts[0].base_poses), clearance=-1.0).plan(ts[0].start, ts[0].goal)


def test_attempts_keep_the_shortest_of_several_searches(blocked):
    """attempts > 1: never longer than one search of the same stream, shorter on some tasks; the
    expert's demonstrations get it too."""
    shorter = 0
    for t in blocked:
        team = armada.Team(t.base_poses)
        one = armada.BiRRT(team, shortcut=True, seed=3).plan(t.start, t.goal)
        best = armada.BiRRT(team, shortcut=True, seed=3, attempts=4).plan(t.start, t.goal)
        if one.success:
            assert best.success and best.path_length <= one.path_length + 1e-12
            assert best.iterations > one.iterations
            shorter += best.path_length < one.path_length - 1e-9
    assert shorter >= 2
    ts = armada.generate_tasks(20, arms=(2, 3), seed=13)
    plain = armada.plan_experts(ts, threads=2, shortcut=True)
    best = armada.plan_experts(ts, threads=2, shortcut=True, attempts=3)
    assert best.meta["attempts"] == 3
    both = plain.success & best.success
    assert (best.path_length[both] <= plain.path_length[both] + 1e-9).all()
    with pytest.raises(ValueError, match="attempts"):
        armada.plan_experts(ts, attempts=0)
    with pytest.raises(ValueError, match="attempts"):
        armada.BiRRT(armada.Team(ts[0].base_poses), attempts=0).plan(ts[0].start, ts[0].goal)


def test_a_seed_fixes_demonstrations_and_birrt_evaluation_on_any_thread_count():
    """plan_experts with either backend (OMPL's sampler is seeded per query) and the BiRRT
    evaluation give the same results on one thread and on two."""
    ts = armada.generate_tasks(16, arms=(2, 3), seed=21)
    timing = {"seconds"}
    for backend in armada.available_planner_backends():
        one = armada.plan_experts(ts, threads=1, backend=backend, seed=5, shortcut=True)
        two = armada.plan_experts(ts, threads=2, backend=backend, seed=5, shortcut=True)
        for name in armada.expert._FIELDS:
            if name not in timing:
                np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=f"{backend} {name}")
        for i in range(len(ts)):
            np.testing.assert_array_equal(one.path(i), two.path(i))
    e1 = armada.evaluate("birrt", ts, threads=1, seed=3, progress=False)
    e2 = armada.evaluate("birrt", ts, threads=2, seed=3, progress=False)
    for name in ("success", "collided", "truncated", "steps"):
        np.testing.assert_array_equal(e1.records[name], e2.records[name], err_msg=name)


def test_plan_experts_cli_resumes_bit_identically(tmp_path, capsys):
    tasks_dir, out = tmp_path / "tasks", tmp_path / "experts"
    assert cli.main(["generate-tasks", "--out", str(tasks_dir), "--num", "30", "--arms", "1-3", "--chunk", "30"]) == 0
    args = ["plan-experts", "--tasks", str(tasks_dir), "--out", str(out), "--threads", "2", "--chunk", "12"]
    assert cli.main(args) == 0
    first = (out / "chunk_000001.experts").read_bytes()
    (out / "chunk_000001.experts").unlink()
    (out / "chunk_000002.experts").write_bytes(b"truncated")
    assert cli.main(args) == 0
    assert armada.ExpertSet.load(str(out / "chunk_000001.experts")).waypoints.tobytes() == \
        armada.ExpertSet(*_fields(first)).waypoints.tobytes()
    assert len(armada.ExpertSet.load(str(out))) == 30
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["by_arm_count"]) == {"1", "2", "3"}
    assert "planned" in capsys.readouterr().out
    assert cli.main(args[:-2] + ["--chunk", "10"]) == 2  # a different data set in the same directory


def _fields(raw: bytes):
    import io
    with np.load(io.BytesIO(raw)) as z:
        return {k: z[k] for k in armada.expert._FIELDS}, z["waypoints"]


@pytest.mark.parametrize("mode", ["static", "dynamic"])
def test_replanning_birrt_solves_tasks_through_the_env(mode):
    ts = armada.generate_tasks(6, arms=2, mode=mode, seed=6)
    env = armada.VecEnv(num_envs=3, tasks=ts, task_order="sequential")
    planner = armada.ReplanningBiRRT(seed=1)
    obs, info = env.reset(seed=0)
    results = {}
    for _ in range(600):
        obs, _, term, trunc, info = env.step(planner.act(env))
        for e in np.flatnonzero(term | trunc):
            results.setdefault(int(info["task_index"][e]), bool(info["success"][e]))
        if len(results) >= 6:
            break
    assert len(results) == 6
    assert sum(results.values()) >= 5, results
    assert (planner.last_episode_time >= 0).all()
