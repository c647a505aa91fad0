"""report.json from result rows, against counts made by hand."""

from __future__ import annotations

from ftcontrol.experiments.campaign.evaluation import campaign_evaluation, significance_lines
from ftcontrol.experiments.campaign.statistics import mcnemar_exact_p, wilson_interval


def _row(strategy: str, joint: str, t: float, done: bool, err: float) -> dict[str, str]:
    return {
        "cell_id": f"{strategy}|{joint}|t={t:.3f}|s=0", "strategy": strategy, "failed_joints": joint,
        "failure_time": str(t), "seed": "0", "task_completed": "true" if done else "false",
        "post_max_position": repr(err), "post_max_orientation": "", "orientation_tolerance": "0.05", "error": "",
    }


def _rows() -> list[dict[str, str]]:
    # A completes 7 of 8 cells, B 3 of 8; B completes one cell A misses (j4 at 2.0)
    outcome_a = [True] * 7 + [False]
    outcome_b = [True, True, False, False, False, False, False, True]
    rows = []
    for i, (oa, ob) in enumerate(zip(outcome_a, outcome_b)):
        joint, t = f"j{1 + i % 4}", 1.0 + i // 4
        rows.append(_row("A", joint, t, oa, 0.001 if oa else 0.02))
        rows.append(_row("B", joint, t, ob, 0.003 if ob else 0.04))
    rows.append({**_row("A", "", 0.0, True, 0.0), "failed_joints": ""})  # no-failure cell: not counted
    return rows


def test_counts_intervals_and_mcnemar() -> None:
    rep = campaign_evaluation(_rows(), tolerances=[0.002, 0.005, 0.05])
    a, b = rep["strategies"]["A"], rep["strategies"]["B"]
    assert (a["failure_cells"], a["completed"], b["completed"]) == (8, 7, 3)
    assert a["ci95"] == list(wilson_interval(7, 8)) and b["completion_rate"] == 3 / 8
    (pair,) = rep["pairs"]
    assert (pair["a_only"], pair["b_only"], pair["cells"]) == (5, 1, 8)
    assert pair["mcnemar_p"] == mcnemar_exact_p(5, 1) and pair["significant"] is False
    assert rep["tolerance_curve"]["post_failure"]["A"] == [7 / 8, 7 / 8, 1.0]
    assert rep["tolerance_curve"]["post_failure"]["B"] == [0.0, 3 / 8, 1.0]
    (line,) = significance_lines(rep)
    assert "not** significant" in line and "A's advantage" in line


def test_identical_outcomes_are_never_significant() -> None:
    rows = [r for r in _rows() if r["strategy"] == "A"]
    rows += [{**r, "strategy": "C", "cell_id": "C|" + r["cell_id"].split("|", 1)[1]} for r in rows]
    rep = campaign_evaluation(rows)
    (pair,) = rep["pairs"]
    assert pair["mcnemar_p"] == 1.0 and not pair["significant"]
    assert "no difference" in significance_lines(rep)[0]
