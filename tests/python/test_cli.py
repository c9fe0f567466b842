
import pytest
from PIL import Image

import armada
from armada import cli


def test_demo_runs_the_policy_and_the_baseline_and_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "demo.gif"
    policy = tmp_path / "p.armadapl"
    armada.Policy.random(hidden=16, seed=0).save(str(policy))
    assert cli.main(["demo", "--arms", "3", "--seed", "2", "--out", str(out), "--episodes", "4",
                     "--policy", str(policy)]) == 0
    text = capsys.readouterr().out
    assert "3 UR5 arms" in text and "native" in text and "fcl" in text and "bullet" in text
    assert "decentralized policy (" in text and "Jacobian baseline (no learning):" in text and "arm 2:" in text
    assert "3 arms, decentralized policy (" in text and "3 arms, Jacobian baseline" in text
    with Image.open(out) as gif:
        assert gif.n_frames >= 2


def test_demo_runs_the_shipped_planner_by_default(capsys):
    # No --policy: the shipped ur5, run as its record says (sampled, homing, behind its filter).
    assert cli.main(["demo", "--arms", "2", "--seed", "3", "--out", "", "--episodes", "3"]) == 0
    text = capsys.readouterr().out
    assert ("decentralized policy (shipped ur5, sampled at T 2, homing within 5 cm, escaping for 25 steps after 50 "
            "without 2 cm of progress, held arms retreating 0.25 rad + safety filter (1 cm") in text
    assert "2 arms, decentralized policy (shipped ur5)" in text


def test_version_names_the_core_build(capsys):
    # armada --version says which build of the core runs (a portable wheel picks one per CPU).
    with pytest.raises(SystemExit) as done:
        cli.main(["--version"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.strip() == f"armada {armada.__version__} (core build: {armada.isa})" and armada.isa == "native"
