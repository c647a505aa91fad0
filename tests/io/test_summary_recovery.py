"""The recovery metrics of summary.json, checked on real runs against the trace itself."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENARIOS
from ftcontrol.experiments.runner import run_scenario
from ftcontrol.sim.scenario import load_scenario


@pytest.mark.parametrize("name", ["iiwa_position_two_failures", "planar4r_circle", "planar3r_hold"])
def test_recovery_metrics_follow_their_definitions(name: str, tmp_path: Path) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    res = run_scenario(sc, out_dir=tmp_path / name, log=False)
    s = json.loads((tmp_path / name / "summary.json").read_text())
    rec = res.record if hasattr(res, "record") else None
    tr = s["tracking"]
    assert s["recovery_window"] == pytest.approx(sc.recovery_window)
    if not s["failures"]:
        assert tr["post_recovery"] is None and s["lock_transient"] is None and s["task_recovered"] is None
        return
    post, recov = tr["post_failure"], tr["post_recovery"]
    assert recov["max_position"] <= post["max_position"] + 1e-15  # a subset of the post-failure steps
    if s["task_completed"]:
        assert s["task_recovered"] is True  # completed implies recovered
    lt = s["lock_transient"]
    assert lt["peak_position"] <= post["max_position"] + 1e-15
    assert max(lt["peak_position"], recov["max_position"]) == pytest.approx(post["max_position"])
    if lt["recovery_time"] is not None:
        assert 0.0 <= lt["recovery_time"] <= s["sim_time"]
        assert s["task_recovered"] is (recov["max_position"] <= s["tolerance"] and (
            recov["max_orientation"] is None or recov["max_orientation"] <= s["orientation_tolerance"]))
    if rec is not None:
        t = np.asarray(rec.t)
        assert t.size == s["control_steps"]
