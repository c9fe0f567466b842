import dataclasses
import json
import os
import struct

import numpy as np
import pytest

import armada
from armada import cli


@pytest.fixture(scope="module")
def small():
    return armada.generate_tasks(40, arms=(1, 4), seed=3, threads=1)


def test_generation_contract(small):
    assert len(small) == 40
    assert small.arm_counts.tolist() == [1 + i % 4 for i in range(40)]
    model = armada.ArmModel.ur5()
    for t in small[:8]:
        checker = armada.CollisionChecker(armada.Team(t.base_poses))
        assert not checker.in_collision(t.start) and not checker.in_collision(t.goal)
        np.testing.assert_allclose(t.target_poses, [model.ee_pose(q, b) for q, b in zip(t.goal, t.base_poses)],
                                   atol=1e-12)
        assert 0 <= t.difficulty <= 1 and t.speed == 0


def test_the_task_list_views_the_sets_arrays(small):
    """to_source() copies nothing but the arm counts: the C++ list reads the set's own arrays,
    keeps them alive after the set is gone, and rejects bad shapes and values with a message."""
    import gc
    source = small.to_source()
    array_bytes = sum(getattr(small, f).nbytes for f in ("speed", "difficulty", "base_poses", "start", "goal",
                                                          "goal_end", "target_poses"))
    assert source.owned_bytes == 40 * 4 + 41 * 8 and source.owned_bytes < array_bytes / 10
    copy = armada.TaskSet(*(np.array(getattr(small, f)) for f in ("arm_counts", "speed", "difficulty", "base_poses",
                                                                  "start", "goal", "goal_end", "target_poses")),
                         dynamic=False)
    view = copy.to_source()
    del copy
    gc.collect()
    got = view.tasks(np.arange(40, dtype=np.uint64))  # the arrays outlive the set that held them
    for name in ("start", "goal", "goal_end", "base_poses", "target_poses", "speed", "difficulty"):
        np.testing.assert_array_equal(got[name], getattr(small, name), err_msg=name)
    env = armada.VecEnv(num_envs=2, tasks=small, task_order="sequential")
    env.reset(seed=0)
    np.testing.assert_array_equal(env.state["joint_positions"][0, :small.arm_counts[0]], small[0].start)
    bad = [np.asarray(getattr(small, f)) for f in ("speed", "difficulty", "base_poses", "start", "goal", "goal_end",
                                                   "target_poses")]
    counts = small.arm_counts.astype(np.int32)
    with pytest.raises(ValueError, match="start"):
        armada._core.TaskList(counts, *bad[:3], bad[3][:, :5], *bad[4:])
    nan = bad[4].copy()
    nan[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        armada._core.TaskList(counts, *bad[:4], nan, *bad[5:])
    with pytest.raises(ValueError, match="goal_end"):
        armada._core.TaskList(counts, *bad[:5], bad[5][:-1], bad[6])


def test_bit_identical_for_any_thread_count(small):
    other = armada.generate_tasks(40, arms=(1, 4), seed=3, threads=2, chunk=7)
    for name in ("base_poses", "start", "goal", "goal_end", "target_poses", "difficulty", "speed"):
        assert getattr(small, name).tobytes() == getattr(other, name).tobytes(), name


def test_dynamic_tasks_have_speed_and_goal_end():
    ts = armada.generate_tasks(6, arms=2, mode="dynamic", seed=1)
    assert ts.dynamic and np.all((ts.speed >= 0.01) & (ts.speed <= 0.15))
    assert not np.array_equal(ts.goal, ts.goal_end)


def test_indexing_slicing_iteration(small):
    assert small[-1].num_arms == small.arm_counts[-1]
    part = small[5:15:2]
    assert len(part) == 5 and part.arm_counts.tolist() == small.arm_counts[5:15:2].tolist()
    np.testing.assert_array_equal(part[1].start, small[7].start)
    assert sum(1 for _ in small) == 40
    with pytest.raises(IndexError):
        small[40]


def test_save_load_round_trip_and_jsonl(small, tmp_path):
    path = tmp_path / "a.tasks"
    small.save(str(path))
    back = armada.TaskSet.load(str(path))
    for name in ("base_poses", "start", "goal", "goal_end", "target_poses", "difficulty", "speed", "arm_counts"):
        np.testing.assert_array_equal(getattr(back, name), getattr(small, name))
    small.to_jsonl(str(tmp_path / "a.jsonl"))
    rows = [json.loads(line) for line in open(tmp_path / "a.jsonl")]
    assert len(rows) == 40 and rows[3]["num_arms"] == 4


def test_damaged_files_never_load(small, tmp_path):
    path = tmp_path / "a.tasks"
    small.save(str(path))
    data = path.read_bytes()
    (tmp_path / "trunc.tasks").write_bytes(data[:-100])
    with pytest.raises(ValueError, match="truncated"):
        armada.TaskSet.load(str(tmp_path / "trunc.tasks"))
    flipped = bytearray(data)
    flipped[200] ^= 0xFF
    (tmp_path / "flip.tasks").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="checksum"):
        armada.TaskSet.load(str(tmp_path / "flip.tasks"))
    (tmp_path / "ver.tasks").write_bytes(data[:8] + struct.pack("<I", 99) + data[12:])
    with pytest.raises(ValueError, match="version 99"):
        armada.TaskSet.load(str(tmp_path / "ver.tasks"))
    (tmp_path / "junk.tasks").write_bytes(b"hello")
    with pytest.raises(ValueError, match="truncated"):
        armada.TaskSet.load(str(tmp_path / "junk.tasks"))


def test_bad_arguments():
    with pytest.raises(ValueError, match="arms"):
        armada.generate_tasks(3, arms=0)
    with pytest.raises(ValueError, match="mode"):
        armada.generate_tasks(3, mode="moving")
    opts = armada.TaskSamplerOptions()
    opts.min_base_distance = 5.0
    opts.max_layouts = 2
    with pytest.raises(RuntimeError, match="could not sample"):
        armada.generate_tasks(2, arms=3, options=opts)


def test_difficulty_bins_and_summary(small):
    assert armada.difficulty_bin(0.2) == "easy" and armada.difficulty_bin(0.5) == "hard"
    assert armada.difficulty_bin(0.51) == "extreme"
    s = small.summary()
    assert sum(v["tasks"] for v in s["by_arm_count"].values()) == 40
    assert all(sum(v["histogram"]) == v["tasks"] for v in s["by_arm_count"].values())


def test_cli_generate_tasks_resumes(tmp_path):
    out = str(tmp_path / "ds")
    args = ["generate-tasks", "--out", out, "--num", "25", "--arms", "1-3", "--seed", "5", "--chunk", "10"]
    assert cli.main(args) == 0
    full = armada.TaskSet.load(out)
    assert len(full) == 25
    # Interrupted run: one chunk missing, one damaged. The rerun restores the same data set.
    os.remove(os.path.join(out, "chunk_000001.tasks"))
    with open(os.path.join(out, "chunk_000002.tasks"), "r+b") as f:
        f.truncate(50)
    assert cli.main(args) == 0
    again = armada.TaskSet.load(out)
    assert again.start.tobytes() == full.start.tobytes()
    summary = json.load(open(os.path.join(out, "summary.json")))
    assert summary["num_tasks"] == 25
    # A different data set in the same directory is refused.
    assert cli.main(["generate-tasks", "--out", out, "--num", "25", "--seed", "6"]) == 2


def _write_original(task, path, dynamic=False):
    pose = lambda p: [list(p[:3]), list(p[3:])]  # noqa: E731
    d = {"base_poses": [pose(b) for b in task.base_poses.tolist()],
         "start_config": task.start.tolist(), "goal_config": task.goal_end.tolist() if dynamic else task.goal.tolist(),
         "target_eff_poses": [pose(t) for t in task.target_poses.tolist()], "difficulty": task.difficulty,
         "ur5_count": task.num_arms, "dynamic_speed": task.speed if dynamic else None,
         "start_goal_config": task.goal.tolist() if dynamic else [None] * task.num_arms}
    with open(path, "w") as f:
        json.dump(d, f)


def test_import_original_json_tasks(small, tmp_path):
    for i in range(5):
        _write_original(small[i], tmp_path / f"{i:03d}.json")
    (tmp_path / "config.json").write_text("{}")  # skipped, as the original's loader does
    imported = armada.TaskSet.from_original(str(tmp_path))
    assert len(imported) == 5 and not imported.dynamic
    np.testing.assert_array_equal(imported.start, small[:5].start)
    np.testing.assert_array_equal(imported.target_poses, small[:5].target_poses)
    dyn = armada.generate_tasks(2, arms=2, mode="dynamic", seed=4)
    ddir = tmp_path / "dyn"
    ddir.mkdir()
    for i in range(2):
        _write_original(dyn[i], ddir / f"{i}.json", dynamic=True)
    back = armada.TaskSet.from_original(str(ddir))
    assert back.dynamic
    np.testing.assert_allclose(back.goal_end, dyn.goal_end)
    np.testing.assert_allclose(back.target_poses, dyn.target_poses, atol=1e-12)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.json").write_text(json.dumps({"start_config": [[0] * 6]}))
    with pytest.raises(ValueError, match="original format"):
        armada.TaskSet.from_original(str(tmp_path / "bad"))


def test_import_original_skips_tasks_that_cannot_be_posed_with_a_reason(small, tmp_path):
    for i in range(4):
        _write_original(small[i], tmp_path / f"{i:03d}.json")
    folded = small[4]
    start = folded.start.copy()
    start[0] = [0, 0, np.pi / 2, 0, 0, 0]  # upper arm level, forearm pointing into the floor
    _write_original(dataclasses.replace(folded, start=start), tmp_path / "004.json")
    beyond = small[5]
    goal = beyond.goal.copy()
    goal[0, 2] = 3.5  # past the elbow's +-pi limit
    _write_original(dataclasses.replace(beyond, goal=goal), tmp_path / "005.json")
    lines = []
    imported = armada.TaskSet.from_original(str(tmp_path), log=lines.append)
    assert len(imported) == 4
    report = imported.import_report
    assert report["files"] == 6 and report["imported"] == 4
    reasons = dict((os.path.basename(f), r) for f, r in report["skipped"])
    assert "start configuration collides under the native geometry" in reasons["004.json"]
    assert "goal configuration outside the joint limits (arm 0)" == reasons["005.json"]
    assert "imported 4 of 6 tasks, skipped 2" in lines[0]
    # Without the check every file is imported as it is.
    assert len(armada.TaskSet.from_original(str(tmp_path), check=False, log=False)) == 6
    only_bad = tmp_path / "only_bad"
    only_bad.mkdir()
    _write_original(dataclasses.replace(folded, start=start), only_bad / "x.json")
    with pytest.raises(ValueError, match="no task could be posed"):
        armada.TaskSet.from_original(str(only_bad), log=False)


def test_workcell_layouts_sample_collision_free_tasks_on_fixed_bases(tmp_path):
    for layout in ("line", "rows", "grid", "ring"):
        ts = armada.generate_tasks(2, arms=(16, 16), seed=9, layout=layout, spacing=0.9, threads=1)
        bases = armada.workcell_layout(16, armada.tasks.sampler_options(layout=layout, spacing=0.9))
        for t in ts:
            np.testing.assert_array_equal(t.base_poses, bases)
            checker = armada.CollisionChecker(armada.Team(t.base_poses))
            assert not checker.in_collision(t.start) and not checker.in_collision(t.goal)
            assert t.difficulty > 0.2
    # The same seed gives the same tasks; the default (random) layout is unchanged by the option.
    a = armada.generate_tasks(3, arms=(20, 20), seed=2, layout="grid", threads=1)
    b = armada.generate_tasks(3, arms=(20, 20), seed=2, layout="grid", threads=2)
    assert a.start.tobytes() == b.start.tobytes()
    assert (armada.generate_tasks(4, arms=(2, 3), seed=1, threads=1).start.tobytes()
            == armada.generate_tasks(4, arms=(2, 3), seed=1, threads=1, layout="random").start.tobytes())
    # The CLI writes a workcell data set and records its layout.
    out = str(tmp_path / "line")
    assert cli.main(["generate-tasks", "--out", out, "--num", "2", "--arms", "32", "--layout", "line",
                     "--spacing", "0.85"]) == 0
    line = armada.TaskSet.load(out)
    assert np.allclose(np.diff(line[0].base_poses[:, 0]), 0.85)
    assert json.load(open(os.path.join(out, "summary.json")))["parameters"]["layout"] == "line"


@pytest.mark.parametrize("kwargs, message", [
    (dict(layout="line", spacing=0.2), "below the 0.3 m that two bases need"),
    (dict(layout="grid", rows=2, columns=3), "holds 6 arms, not 8"),
    (dict(layout="ring", columns=4), "no rows or columns"),
    (dict(layout="hexagon"), "unknown layout 'hexagon'"),
    (dict(spacing=0.5), "random layout has no spacing"),
])
def test_a_layout_that_cannot_hold_the_arms_is_refused_with_the_reason(kwargs, message, tmp_path, capsys):
    with pytest.raises(ValueError, match=message):
        armada.generate_tasks(100000, arms=(8, 8), **kwargs)
    if kwargs.get("layout") in ("line", "grid"):
        flags = [f"--{k}={v}" for k, v in kwargs.items()]
        out = tmp_path / "bad"
        assert cli.main(["generate-tasks", "--out", str(out), "--num", "5", "--arms", "8", *flags]) == 2
        assert message in capsys.readouterr().err
        assert not out.exists()
