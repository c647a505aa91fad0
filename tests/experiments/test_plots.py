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
