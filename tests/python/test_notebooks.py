"""The notebooks run top to bottom through the public API (tiny budgets)."""

from pathlib import Path

import pytest

pytest.importorskip("armada._learn", reason="armada._learn not built (libtorch-dev not installed)")
nbformat = pytest.importorskip("nbformat", reason="nbformat not installed (pip install -e .[test])")
nbclient = pytest.importorskip("nbclient", reason="nbclient not installed (pip install -e .[test])")

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"


def run_notebook(name: str, parameters: str, cwd: Path):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    cells = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(cells) == 1, f"{name} needs exactly one cell tagged 'parameters'"
    cells[0].source = parameters
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


def test_train_notebook_trains_evaluates_and_records(tmp_path):
    params = ('RUN_DIR = "run"\nARMS = [1, 1]\n'
              'BUDGET = dict(prefill_demonstrations=30, bc_updates=20, bc_dagger_rounds=1, bc_dagger_tasks=4, '
              'bc_dagger_updates=5, critic_warmup_updates=2, total_updates=10, '
              'eval_every=5, eval_tasks=4, checkpoint_every=5, hidden=16, actor_widths=[16, 12], critic_widths=[16], '
              'batch=32, warmup=100, num_envs=4, replay=2000, demo_buffer=2000)\nEVAL_TASKS = 3')
    nb = run_notebook("train.ipynb", params, tmp_path)
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "success" in outputs
    assert (tmp_path / "run" / "policy.armadapl").exists() and (tmp_path / "run" / "episode.gif").exists()
    # Running it again resumes the finished run instead of failing on the existing directory.
    run_notebook("train.ipynb", params, tmp_path)


def test_evaluate_notebook_runs_every_planner_and_writes_the_report(tmp_path):
    params = 'PER_ARMS = 2\nARMS = (1, 2)\nDYNAMIC_PER_ARMS = 1\nOUT = "ev"\nPOLICY = None'  # the shipped policy
    run_notebook("evaluate.ipynb", params, tmp_path)
    report = (tmp_path / "ev" / "report" / "report.md").read_text()
    assert "Table 1" in report and "Fig. 6" in report
