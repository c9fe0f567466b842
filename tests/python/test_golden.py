"""Golden results (tests/python/golden.py): a fixed, seeded evaluation of each planner gives
exactly the outcomes committed in golden/outcomes.json, so that a change of behaviour fails here
and is either fixed or rewritten on purpose (``golden.py --write``, said in the commit)."""

import json

import pytest

import golden


@pytest.mark.parametrize("name", list(golden.cases()))
def test_each_planner_gives_its_committed_outcomes(name):
    committed = json.loads(golden.GOLDEN.read_text())
    assert name in committed, f"no committed outcomes for {name}: run tests/python/golden.py --write"
    got = golden.outcomes(name)
    assert got["num_arms"] == committed[name]["num_arms"], "the golden task set changed"
    diff = golden.differences(name, committed[name], got)
    assert not diff, "outcomes changed:\n" + "\n".join(diff[:20])


def test_the_comparison_names_the_tasks_that_differ():
    base = {"success": [1, 0], "collided": [0, 1], "truncated": [0, 0], "steps": [40, 12], "num_arms": [2, 2]}
    assert golden.differences("x", base, base) == []
    moved = dict(base, steps=[40, 13])
    (line,) = golden.differences("x", base, moved)
    assert "task 1 (2 arms)" in line and "'steps': 12" in line and "'steps': 13" in line
