"""benchmarks/sensitivity.py: the level scenarios it writes are the base scenario with the
stated changes, and a tolerance level's re-judged rows count what a brute-force count over the
stored errors gives."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

from conftest import ROOT, SCENARIOS
from ftcontrol.sim.scenario import load_scenario


def _harness() -> ModuleType:
    spec = importlib.util.spec_from_file_location("sensitivity", ROOT / "benchmarks" / "sensitivity.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_level_scenario_is_the_base_with_the_changes(tmp_path: Path) -> None:
    h = _harness()
    base = SCENARIOS / "campaign_iiwa.toml"
    changes = {"controller": {"rate": 50.0, "position_gain": 40.0}, "path": {"recovery_window": 1.0},
               "model_error": {"length": 0.05, "mass": 0.02, "seed": 3}}
    p = tmp_path / "level.toml"
    p.write_text(h.level_scenario(base, "level", changes), encoding="utf-8")
    got, ref = load_scenario(p), load_scenario(base)
    assert got.model_path == ref.model_path
    assert got.controller == ref.controller.with_changes(rate=50.0, position_gain=40.0)
    assert got.path.recovery_window == 1.0 and got.path.tolerance == ref.path.tolerance
    assert got.model_error is not None and (got.model_error.length, got.model_error.mass, got.model_error.seed) == (0.05, 0.02, 3)
    assert got.initial == ref.initial and got.name == "level"


def test_rejudged_rows_count_the_stored_errors(tmp_path: Path) -> None:
    h = _harness()
    errs = {"min-norm": [0.001, 0.004, 0.008, 0.02], "relative-softmin": [0.001, 0.003, 0.004, 0.009]}
    rec = {"min-norm": [0.001, 0.002, 0.006, 0.009], "relative-softmin": [0.001, 0.001, 0.002, 0.003]}
    rows = []
    for s, e in errs.items():
        for k, (x, y) in enumerate(zip(e, rec[s])):
            rows.append({"cell_id": f"{s}|j{k + 1}|t=1.000|s=0|task={k}", "strategy": s, "failed_joints": f"j{k + 1}",
                         "failure_time": "1.0", "seed": "0", "task": str(k), "start": "scenario", "mode": "locked",
                         "error": "", "tolerance": "0.005", "post_max_position": repr(x), "post_max_orientation": "",
                         "post_recovery_max_position": repr(y), "task_completed": "true" if x <= 0.005 else "false",
                         "task_recovered": "true" if y <= 0.005 else "false"})
    with open(tmp_path / "results.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (tmp_path / "campaign.json").write_text(json.dumps({"arguments": {"strategies": list(errs)}}), encoding="utf-8")
    for tol in (0.002, 0.005, 0.01):
        rep = h.rejudged_report(tmp_path, tol)
        for s in errs:
            assert rep["strategies"][s]["completed"] == sum(x <= tol for x in errs[s])
            assert rep["strategies"][s]["recovered"] == sum(y <= tol for y in rec[s])
    rows[0]["task_completed"] = "false"  # a flag the stored error does not give: refused
    with open(tmp_path / "results.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(SystemExit, match="task_completed"):
        h.rejudged_report(tmp_path, 0.002)
