"""The evaluation report: the paper's Table 1, a side-by-side table of planners, a team-size
table with 95% intervals, Fig. 5 and Fig. 6, from evaluation results
(:class:`armada.evaluate.EvaluationResult`; ``armada report``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .evaluate import EvaluationResult, format_seconds


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95% at z 1.96); (nan, nan) for n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def team_table(result: EvaluationResult) -> str:
    """A markdown table of ``result`` by team size: tasks, success with its 95% Wilson interval,
    collided, timed out, the share of episodes that ended in a deadlock where the result has the
    deadlock columns (:data:`armada.evaluate.DEADLOCK_FIELDS`), and the median compute time."""
    r = result.records
    deadlocks = "deadlock_at_end" in r
    extra = " ended in a deadlock |" if deadlocks else ""
    lines = ["| arms | tasks | success (95% interval) | collided | timed out |" + extra + " compute time (median) |",
             "|---|---|---|---|---|" + ("---|" if deadlocks else "") + "---|"]
    for n in result.arm_counts():
        m = r["num_arms"] == n
        k, total = int(r["success"][m].sum()), int(m.sum())
        lo, hi = wilson_interval(k, total)
        cells = [str(n), str(total), f"{100 * k / total:.1f}% ({100 * lo:.1f}-{100 * hi:.1f})",
                 f"{100 * r['collided'][m].mean():.1f}%", f"{100 * r['truncated'][m].mean():.1f}%"]
        if deadlocks:
            cells.append(f"{100 * r['deadlock_at_end'][m].mean():.1f}%")
        cells.append(format_seconds(float(np.median(r["compute_time"][m]))))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report(results, out, title: str = "armada evaluation") -> Path:
    """Writes ``out/report.md`` and its figures for a list of results (or result directories):
    Table 1 (static success by arm count and difficulty, one table per planner), Table 2 (the
    average success of every static result side by side: the ablations), a team-size table of
    each result (:func:`team_table`: 95% intervals, failures, deadlocks), Fig. 5 (compute time
    against arm count, fig5_time.png) and Fig. 6 (dynamic success by speed band,
    fig6_dynamic.png). Returns the report's path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    results = [r if isinstance(r, EvaluationResult) else EvaluationResult.load(r) for r in results]
    if not results:
        raise ValueError("expected at least one result")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    static = [r for r in results if not r.dynamic]
    dynamic = [r for r in results if r.dynamic]
    lines = [f"# {title}", "",
             "Success: every arm within 2 cm / 0.1 rad of its target at some step, no collision, at most 500 "
             "steps. Cells give the success rate and, in parentheses, the number of tasks in the bin. As in the "
             "original, the easy / medium / hard columns hold only tasks of difficulty <= 0.5 while the average "
             "holds every task of that arm count; the extreme column (> 0.5) shows the rest. Compute time is per "
             "task on one thread.", ""]
    for r in static:
        lines += [f"## Table 1: {r.label}, static targets ({len(r)} tasks)", "", r.table(), ""]
    if len(static) > 1:
        arms = sorted(set().union(*(r.arm_counts() for r in static)))
        lines += ["## Table 2: average static success by planner", "",
                  "| planner | " + " | ".join(str(n) for n in arms) + " | all |", "|---|" + "---|" * (len(arms) + 1)]
        for r in static:
            cells = [f"{100 * r.success_rate(r.records['num_arms'] == n):.1f}%" if n in r.arm_counts() else "-"
                     for n in arms]
            lines.append(f"| {r.label} | " + " | ".join(cells) + f" | {100 * r.success_rate():.1f}% |")
        lines.append("")
    for r in results:
        kind = "dynamic" if r.dynamic else "static"
        lines += [f"## By team size: {r.label}, {kind} targets", "", team_table(r), ""]
    if static:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        static[0].plot("time", others=static[1:], ax=axes[0])
        axes[0].set_title("Fig. 5: computation time (static tasks)")
        static[0].plot("success", others=static[1:], ax=axes[1])
        axes[1].set_title("success (static tasks)")
        fig.tight_layout()
        fig.savefig(out / "fig5_time.png", dpi=110)
        plt.close(fig)
        lines += ["## Fig. 5: computation time against arm count", "", "![Fig. 5](fig5_time.png)", ""]
    for r in dynamic:
        lines += [f"## Fig. 6 data: {r.label}, dynamic targets ({len(r)} tasks)", "", r.table(), ""]
    if dynamic:
        fig, ax = plt.subplots(figsize=(7, 4))
        dynamic[0].plot("speed", others=dynamic[1:], ax=ax)
        ax.set_title("Fig. 6: dynamic targets by speed band")
        fig.tight_layout()
        fig.savefig(out / "fig6_dynamic.png", dpi=110)
        plt.close(fig)
        lines += ["## Fig. 6: dynamic success by speed band", "", "![Fig. 6](fig6_dynamic.png)", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


__all__ = ["report", "team_table", "wilson_interval"]
