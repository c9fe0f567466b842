import os

from PIL import Image

from armada import cli


def test_demo_runs_the_baseline_and_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "demo.gif"
    assert cli.main(["demo", "--arms", "3", "--seed", "2", "--out", str(out), "--episodes", "4"]) == 0
    text = capsys.readouterr().out
    assert "3 UR5 arms" in text and "native" in text and "fcl" in text and "bullet" in text
    assert "Jacobian baseline on this task" in text and "arm 2:" in text
    assert "3 arms: success" in text
    with Image.open(out) as gif:
        assert gif.n_frames >= 2
