"""The risk map (ftcontrol.experiments.risk, ``ftcontrol risk``): the oracle's grid against
dense simulation of every cell (a run with that joint locked at that time), the files it
writes (risk.json, risk_map.png, run.rrd read back with the Rerun SDK), its output-folder
rules and its one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PLANAR3R

from ftcontrol import cli
from ftcontrol.experiments import run_scenario
from ftcontrol.experiments.risk import OracleJudge, SimulationJudge, nominal_motion, risk_map
from ftcontrol.io.rerun_read import read_series
from ftcontrol.sim.scenario import load_scenario

# a 1.6 m line down from q = (0, 1.5, -1): j2's locks die in the middle of the path, the others live
SCENARIO = f"""
name = "risk-line"
[model]
path = "{PLANAR3R.as_posix()}"
task = "planar-xy"
[path]
type = "line"
duration = 3.0
offset = [0.5, -1.5, 0.0]
settle = 0.3
[controller]
strategy = "min-norm"
[initial]
q = [0.0, 1.5, -1.0]
[[failures]]
joint = "j1"
time = 1.0
"""


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("risk") / "risk_line.toml"
    p.write_text(SCENARIO)
    return p


def test_oracle_grid_against_dense_simulation(scenario_file: Path) -> None:
    """Every cell of a 3 x 6 grid against a simulated run with that joint locked at t_k
    under the nominal's strategy (survivable: ``task_recovered``). A survivable verdict of
    the oracle is a witness: that run recovers, in every cell. The oracle is stricter than
    the simulation (exact reach, no lag beyond the speed limits, where ``task_recovered``
    allows 5 mm and a 0.5 s recovery window), so a fatal verdict may meet a recovered run,
    but only where that run pressed the arm to its limits (the QP relaxed the task)."""
    sc = load_scenario(scenario_file)
    nominal = nominal_motion(sc)
    assert nominal.scenario.failures == [] and nominal.result.summary["task_completed"] is True
    oracle, _ = risk_map(sc, instants=6, judge=OracleJudge(), nominal=nominal)
    dense, _ = risk_map(sc, instants=6, judge=SimulationJudge(), nominal=nominal)
    np.testing.assert_allclose(oracle.times, np.arange(6) * 0.5)
    assert oracle.survives.any() and oracle.fatal.any()
    assert not np.any(oracle.survives & ~dense.survives), "a witness whose run loses the task"
    differ = np.argwhere(oracle.survives != dense.survives)
    assert len(differ) <= 2, differ
    for a, k in differ:
        cell = nominal.scenario.with_overrides(failures=[{"joint": oracle.joint_names[a], "time": float(oracle.times[k])}])
        rec = run_scenario(cell, strategy="min-norm", log=False).record
        assert rec.slack[rec.t >= oracle.times[k]].any()


def test_risk_command_writes_json_png_and_recording(scenario_file: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert cli.main(["risk", str(scenario_file), "--instants", "6", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "risk-line [min-norm]" in text and "locks fatal" in text
    doc = json.loads((out / "risk.json").read_text())
    assert doc["joints"] == ["j1", "j2", "j3"] and doc["judge"] == "oracle" and doc["strategy"] == "min-norm"
    survives = np.array(doc["survives"], dtype=bool)
    assert survives.shape == (3, 6) and doc["fatal_cells"] == int((~survives).sum())
    assert doc["per_joint"]["j1"]["fatal_times"] == [t for t, ok in zip(doc["times"], survives[0]) if not ok]
    from matplotlib.image import imread

    img = imread(out / "risk_map.png")
    assert img.shape[0] > 300 and img.shape[1] > 600
    # the recording: the run's plots and the risk map as points at row a + 1 where fatal / survivable
    rrd = out / "run.rrd"
    t, fatal = read_series(rrd, "risk/fatal")
    np.testing.assert_allclose(t, doc["times"])
    rows = np.arange(1, 4)[None, :] * np.ones((6, 1))
    np.testing.assert_array_equal(np.isnan(fatal), survives.T)
    np.testing.assert_array_equal(fatal[~np.isnan(fatal)], rows[~survives.T])
    _, ok = read_series(rrd, "risk/survivable")
    np.testing.assert_array_equal(~np.isnan(ok), survives.T)
    tq, q = read_series(rrd, "joints/q")
    assert q.shape[1] == 3 and tq[-1] == pytest.approx(3.3, abs=0.02)
    # a second run into the same folder is refused, --force replaces it
    assert cli.main(["risk", str(scenario_file), "--instants", "6", "--out", str(out)]) == 2
    assert "--out" in capsys.readouterr().err
    assert cli.main(["risk", str(scenario_file), "--instants", "6", "--out", str(out), "--force", "--no-log"]) == 0
    assert not (out / "run.rrd").exists() and (out / "risk.json").is_file()


def test_bad_instants_is_one_line(scenario_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["risk", str(scenario_file), "--instants", "0", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--instants" in err
    assert not (tmp_path / "o").exists()
