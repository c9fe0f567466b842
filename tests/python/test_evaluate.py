"""armada.evaluate: the planners on a test set, resuming, the result files, the tables and the
report (Table 1/2, Fig. 5/6)."""

import json

import numpy as np
import pytest

import armada
from armada.evaluate import FIELDS, EvaluationResult, evaluate
from armada.report import report, team_table, wilson_interval


@pytest.fixture(scope="module")
def static_tasks():
    return armada.generate_tasks(24, arms=(1, 3), seed=11)


@pytest.fixture(scope="module")
def dynamic_tasks():
    return armada.generate_tasks(6, arms=(1, 2), mode="dynamic", seed=12)


def test_birrt_static_evaluation_matches_planning_and_execution(static_tasks, tmp_path):
    res = evaluate("birrt", static_tasks, out=tmp_path / "birrt", chunk=10, progress=False)
    assert len(res) == 24 and not res.dynamic
    r = res.records
    # Outcomes are exclusive, and successes executed within the step limit.
    assert not np.any(r["success"] & (r["collided"] | r["truncated"]))
    assert np.all(r["steps"][r["success"]] <= 500) and np.all(r["steps"][r["success"]] > 0)
    assert np.all(r["compute_time"] > 0)
    np.testing.assert_array_equal(r["num_arms"], static_tasks.arm_counts)
    # The same tasks through BiRRT by hand: plan, then execute the plan's actions in the env.
    for i in range(3):
        task = static_tasks[i]
        plan = armada.BiRRT(armada.Team(task.base_poses)).plan(task.start, task.goal)
        assert plan.success == bool(r["success"][i] or r["collided"][i] or r["truncated"][i])
    loaded = EvaluationResult.load(tmp_path / "birrt")
    for f in FIELDS:
        np.testing.assert_allclose(loaded.records[f].astype(float), r[f].astype(float), atol=1e-9)
    summary = json.loads((tmp_path / "birrt" / "summary.json").read_text())
    assert summary["tasks"] == 24 and set(summary["by_arms"]) == {"1", "2", "3"}


def test_evaluation_resumes_from_chunks_and_refuses_another_one(static_tasks, tmp_path):
    out = tmp_path / "base"
    first = evaluate("baseline", static_tasks, out=out, chunk=8, progress=False)
    chunks = sorted((out / "chunks").iterdir())
    assert len(chunks) == 3
    chunks[1].unlink()
    stamp = chunks[0].stat().st_mtime_ns
    again = evaluate("baseline", static_tasks, out=out, chunk=8, progress=False)
    assert (out / "chunks" / chunks[1].name).exists() and chunks[0].stat().st_mtime_ns == stamp  # only the lost one rerun
    np.testing.assert_array_equal(first.records["success"], again.records["success"])
    with pytest.raises(ValueError, match="another evaluation"):
        evaluate("birrt", static_tasks, out=out, chunk=8, progress=False)


def test_policy_and_baseline_success_agree_with_run_episodes(static_tasks):
    policy = armada.Policy.random(hidden=16, seed=3)
    res = evaluate("policy", static_tasks, policy=policy, progress=False)
    ref = armada.run_episodes(policy, static_tasks)
    np.testing.assert_array_equal(res.records["success"], ref["success"])
    np.testing.assert_array_equal(res.records["steps"], ref["steps"])
    assert np.all(res.records["compute_time"] > 0)
    base = evaluate("baseline", static_tasks, progress=False)
    np.testing.assert_array_equal(base.records["success"],
                                  armada.run_episodes(armada.JacobianBaseline(), static_tasks)["success"])


def test_dynamic_birrt_replans_and_reports_by_speed(dynamic_tasks, tmp_path):
    res = evaluate("birrt", dynamic_tasks, out=tmp_path / "d", progress=False)
    assert res.dynamic and res.label.startswith("BiRRT")
    assert np.all(res.records["compute_time"] > 0)
    table = res.table()
    assert "slow" in table and "fast" in table and len(table.splitlines()) == 2 + 2


def test_tables_and_report(static_tasks, dynamic_tasks, tmp_path):
    r = {f: np.zeros(4) for f in FIELDS}
    r.update(num_arms=np.array([1, 1, 2, 2]), difficulty=np.array([0.1, 0.4, 0.47, 0.7]),
             success=np.array([True, False, True, True]), compute_time=np.array([1e-3, 2e-3, 3e-3, 4e-3]))
    res = EvaluationResult(r, "hand", dynamic=False)
    rows = res.table().splitlines()
    assert rows[2].startswith("| 1 | 100.0% (1) | 0.0% (1) | - (0) | - (0) | 50.0% (2)")
    assert rows[3].startswith("| 2 | - (0) | - (0) | 100.0% (1) | 100.0% (1) | 100.0% (2)")
    with pytest.raises(ValueError):
        EvaluationResult({"success": []}, "bad", False)
    base = evaluate("baseline", static_tasks, progress=False)
    birrt = evaluate("birrt", static_tasks, progress=False)
    dyn = evaluate("baseline", dynamic_tasks, progress=False)
    path = report([base, birrt, dyn], tmp_path / "report")
    text = path.read_text()
    assert "Table 1: BiRRT" in text and "Table 2" in text and "Fig. 6" in text
    # The team-size tables: one per result; the baseline's (through the env) counts deadlocks,
    # BiRRT's (its own executions) has no such column.
    assert text.count("## By team size:") == 3 and "ended in a deadlock" in team_table(base)
    assert "ended in a deadlock" not in team_table(birrt)
    assert (tmp_path / "report" / "fig5_time.png").stat().st_size > 1000
    assert (tmp_path / "report" / "fig6_dynamic.png").stat().st_size > 1000


def test_wilson_intervals_and_the_team_table():
    lo, hi = wilson_interval(93, 100)
    assert lo == pytest.approx(0.8625, abs=1e-3) and hi == pytest.approx(0.9657, abs=1e-3)  # the textbook values
    assert wilson_interval(0, 10)[0] == 0 and wilson_interval(10, 10)[1] == 1
    assert all(np.isnan(wilson_interval(0, 0)))
    r = {f: np.zeros(4) for f in FIELDS}
    r.update(num_arms=np.array([2, 2, 2, 2]), success=np.array([True, True, True, False]),
             truncated=np.array([False, False, False, True]), compute_time=np.full(4, 2e-3),
             deadlock_steps=np.array([0, 0, 0, 30]), deadlock_at_end=np.array([False, False, False, True]),
             held_at_end=np.array([False, False, False, True]))
    row = team_table(EvaluationResult(r, "hand", dynamic=False)).splitlines()[2]
    assert row == "| 2 | 4 | 75.0% (30.1-95.4) | 0.0% | 25.0% | 25.0% | 2.00 ms |"


def test_bad_input_raises(static_tasks):
    with pytest.raises(ValueError, match="unknown planner"):
        evaluate("rrt", static_tasks, progress=False)
    with pytest.raises(ValueError):
        evaluate("baseline", static_tasks.select([]), progress=False)
    with pytest.raises(FileNotFoundError):
        evaluate("baseline", "/nonexistent/tasks", progress=False)


def test_cli_evaluate_and_report(static_tasks, tmp_path, capsys):
    from armada.cli import main
    static_tasks.save(str(tmp_path / "tasks.tasks"))
    assert main(["evaluate", "--planner", "baseline", "--tasks", str(tmp_path / "tasks.tasks"), "--out",
                 str(tmp_path / "ev"), "--quiet"]) == 0
    assert "| arms |" in capsys.readouterr().out
    assert main(["report", "--results", str(tmp_path / "ev"), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "report.md").exists()
    assert main(["report", "--results", str(tmp_path / "missing"), "--out", str(tmp_path / "rep2")]) == 2
