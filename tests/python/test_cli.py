import os

from armada import cli


def test_demo_runs_and_draws(tmp_path, capsys):
    out = tmp_path / "demo.png"
    assert cli.main(["demo", "--arms", "3", "--seed", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "3 UR5 arms" in text and "native" in text and "fcl" in text and "bullet" in text
    assert out.exists() and os.path.getsize(out) > 10_000
    assert open(out, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
