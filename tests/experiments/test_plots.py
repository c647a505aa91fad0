"""Campaign heat maps share one logarithmic colour scale; compare plots mark failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ftcontrol.experiments.campaign.heatmaps import shared_scale, write_heatmap
from ftcontrol.experiments.compare_plots import FailureMark, write_plots


def _rows(strategy: str, errs_mm: list[float]) -> list[dict[str, str]]:
    return [{"strategy": strategy, "failed_joints": f"j{i + 1}", "failure_time": "1.0", "post_max_position": str(e / 1e3),
             "task_completed": "true", "tolerance": "0.005"} for i, e in enumerate(errs_mm)]


def test_shared_scale_spans_every_strategy_and_the_tolerance() -> None:
    a = np.array([[0.2, 0.5]])
    b = np.array([[40.0, np.nan]])
    sc = shared_scale([a, b], _rows("x", [1.0]))
    assert sc.tolerance_mm == 5.0
    assert sc.vmin <= 0.2 and sc.vmax >= 40.0  # one outlier does not get its own scale
    assert sc.vmin <= 5.0 / 3 and sc.vmax >= 15.0


def test_heatmaps_written_with_one_scale(tmp_path: Path) -> None:
    rows_a, rows_b = _rows("a", [0.1, 0.3, 0.2]), _rows("b", [50.0, 0.4, 0.2])
    from ftcontrol.experiments.campaign.heatmaps import heatmap_grid

    grids = [heatmap_grid(r, ["j1", "j2", "j3"], [1.0])[2] for r in (rows_a, rows_b)]
    sc = shared_scale(grids, rows_a + rows_b)
    for name, rows in (("a", rows_a), ("b", rows_b)):
        p = write_heatmap(tmp_path / f"h_{name}.png", name, rows, ["j1", "j2", "j3"], [1.0], sc)
        assert p.stat().st_size > 1000


def test_compare_plots_with_identical_strategies(tmp_path: Path) -> None:
    t = np.linspace(0, 2, 50)
    s = {"t": t, "min_r": 0.5 + 0 * t, "w": 0.1 + 0 * t, "pos_err": 1e-4 * (1 + t), "ori_err": np.full_like(t, np.nan)}
    paths = write_plots(tmp_path, {"a": s, "b": dict(s)}, [FailureMark("j2", 1.0, 1.2)], "x", has_orientation=False)
    assert [p.name for p in paths] == ["min_r.png", "w.png", "tracking_error.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


# ---------------------------------------------------------------------------- both endpoints side by side
def test_recovery_grid_and_panel_beside_completion(tmp_path: Path) -> None:
    from matplotlib.image import imread

    from ftcontrol.experiments.campaign.heatmaps import heatmap_grid

    rows = _rows("a", [8.0, 9.0, 2.0])
    for r, rec, err in zip(rows, ("true", "", "false"), ("0.0001", "", "0.007")):
        r.update(task_completed="false", task_recovered=rec, post_recovery_max_position=err)
    sets, _, M, done = heatmap_grid(rows, ["j1", "j2", "j3"], [1.0], "recovery")
    assert sets == ["j1", "j2", "j3"]
    assert done[("j1", "1.000")] == [True] and done[("j2", "1.000")] == [None] and done[("j3", "1.000")] == [False]
    # post-recovery error where judged; the post-failure one where the window covered the rest of the run
    assert np.allclose(M[:, 0], [0.1, 9.0, 7.0])
    both = imread(write_heatmap(tmp_path / "both.png", "a", rows, ["j1", "j2", "j3"], [1.0]))
    one = imread(write_heatmap(tmp_path / "one.png", "a", _rows("a", [8.0, 9.0, 2.0]), ["j1", "j2", "j3"], [1.0]))
    assert both.shape[1] > 1.5 * one.shape[1]  # a second (recovery) panel


def test_tables_put_recovery_beside_completion() -> None:
    from ftcontrol.experiments.campaign.report import REPORT_HEADINGS
    from ftcontrol.experiments.compare import COLUMNS

    names = [k for k, _ in COLUMNS]
    assert names.index("task_recovered") == names.index("task_completed") + 1
    assert "post_recovery_max_position_mm" in names
    assert REPORT_HEADINGS[:2] == ("rank", "rank by recovery")
    h = list(REPORT_HEADINGS)
    assert h.index("recovered after failure") == h.index("completed after failure") + 1


def test_tracking_plot_says_each_strategys_outcome(tmp_path: Path) -> None:
    t = np.linspace(0, 2, 50)
    s = {"t": t, "min_r": 0.5 + 0 * t, "w": 0.1 + 0 * t, "pos_err": 1e-4 * (1 + t), "ori_err": np.full_like(t, np.nan)}
    sm = {"task_completed": False, "task_recovered": True, "tolerance": 0.005, "orientation_tolerance": 0.05,
          "recovery_window": 0.5}
    paths = write_plots(tmp_path, {"a": s}, [FailureMark("j2", 1.0, 1.0)], "x", False, {"a": sm})
    assert paths[-1].stat().st_size > 1000
    from ftcontrol.experiments.compare_plots import _outcome

    assert _outcome(False, True) == "completed no, recovered yes" and _outcome(True, None) == "completed yes, recovered -"
