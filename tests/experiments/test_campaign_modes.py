"""Campaigns by failure mode (``--modes locked,free``, ``--detection-delay``) and the
``guaranteed`` column of ``ft-limits`` (Roberts, Jamisola and Maciejewski 2007): every
campaign cell whose failure fell inside the certified ranges recovers its task."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import SCENARIOS, write_planar3r_scenario

from ftcontrol.cli import main
from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign import plan_cells, read_results, resolve_campaign
from ftcontrol.experiments.campaign.plan import FREE_DETECTION_DELAY, detection_delays, parse_modes
from ftcontrol.experiments.campaign.store import flatten_summary
from ftcontrol.sim.ft_limits import FT_SEARCH, certify_limits
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

FT_SCENARIO = SCENARIOS / "campaign_planar3r_ft.toml"


def test_cells_multiply_by_mode_and_locked_ids_are_unchanged(tmp_path: Path) -> None:
    sc = load_scenario(write_planar3r_scenario(tmp_path))
    locked = plan_cells(sc, ["min-norm"], ["j1", "j2"], [0.3], 1, 1, 0)
    both = plan_cells(sc, ["min-norm"], ["j1", "j2"], [0.3], 1, 1, 0, modes=["locked", "free"],
                      delays={"locked": 0.0, "free": 0.25})
    assert len(locked) == 1 + 2 and len(both) == 1 + 2 * 2  # the no-failure cell is shared by the modes
    assert {c.cell_id for c in locked} <= {c.cell_id for c in both}
    free = [c for c in both if c.mode == "free"]
    assert sorted(c.cell_id for c in free) == ["min-norm|j1|t=0.300|s=0|mode=free", "min-norm|j2|t=0.300|s=0|mode=free"]
    assert free[0].failures() == [{"joint": free[0].joints[0], "time": 0.3, "mode": "free", "detection_delay": 0.25}]
    assert [c.failures()[0]["detection_delay"] for c in both if c.mode == "locked" and c.joints] == [0.0, 0.0]
    plan = resolve_campaign(write_planar3r_scenario(tmp_path, name="q"), strategies="min-norm", times="1")
    assert "modes" not in plan.arguments  # a locked-only campaign's manifest is as before


def test_modes_and_delay_parsing() -> None:
    assert parse_modes("free, locked") == ["free", "locked"]
    assert detection_delays(["locked", "free"], None) == {"locked": 0.0, "free": FREE_DETECTION_DELAY}
    assert detection_delays(["locked", "free"], 0.5) == {"locked": 0.5, "free": 0.5}
    for bad in ("", "stuck", "free,free", ","):
        with pytest.raises(InputError, match="--modes"):
            parse_modes(bad)
    for d in (-0.1, float("nan"), float("inf"), 1e6):
        with pytest.raises(InputError, match="--detection-delay"):
            detection_delays(["free"], d)


def test_bad_modes_and_delay_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = write_planar3r_scenario(tmp_path)
    for bad in (["--modes", "stuck"], ["--modes", "free,free"], ["--modes", ""], ["--detection-delay", "-1"],
                ["--detection-delay", "nan"], ["--detection-delay", "soon"]):
        argv = ["campaign", str(sc), "--strategies", "min-norm", "--times", "1", *bad, "--out", str(tmp_path / "x")]
        code = _exit_code(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2 and "\n" not in err and bad[0] in err, (bad, err)
    assert not (tmp_path / "x").exists()


def _exit_code(argv: list[str]) -> int:
    """``main``'s status, also when argparse exits (a value its type cannot parse)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_flatten_guaranteed_needs_every_failure_certified() -> None:
    f = {"failure_angle": 0.1, "locked_angle": 0.2}
    assert flatten_summary({"failures": []})["guaranteed"] is None
    assert flatten_summary({"failures": [{**f, "guaranteed": None}]})["guaranteed"] is None
    row = flatten_summary({"failures": [{**f, "guaranteed": True}]})
    assert row["guaranteed"] is True and row["failure_angle"] == 0.1 and row["locked_angle"] == 0.2
    assert flatten_summary({"failures": [{**f, "guaranteed": True}, {**f, "guaranteed": False}]})["guaranteed"] is False


@pytest.fixture(scope="module")
def ft_campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ft") / "c"
    assert main(["campaign", str(FT_SCENARIO), "--strategies", "ft-limits,min-norm", "--times", "2",
                 "--modes", "locked,free", "--out", str(out)]) == 0
    return out


def test_every_guaranteed_cell_recovers_its_task(ft_campaign: Path) -> None:
    rows = [r for r in read_results(ft_campaign / "results.csv") if r["failed_joints"]]
    ft = [r for r in rows if r["strategy"] == "ft-limits"]
    assert len(ft) == 3 * 2 * 2 and not any(r["error"] for r in rows)
    assert all(r["guaranteed"] == "" for r in rows if r["strategy"] == "min-norm")  # no certificate
    # guaranteed is what the certificate says of the angle the joint locked at, computed here anew
    sim = build_simulation(load_scenario(FT_SCENARIO), strategy="ft-limits")
    cert = certify_limits(sim.kinematics, sim.path, sim.q0, **FT_SEARCH)
    names = list(sim.kinematics.joint_names)
    for r in ft:
        assert r["guaranteed"] == ("true" if cert.contains(names.index(r["failed_joints"]), float(r["locked_angle"])) else "false")
    guaranteed = [r for r in ft if r["guaranteed"] == "true"]
    assert {r["mode"] for r in guaranteed} == {"locked", "free"}  # the claim is not vacuous in either mode
    assert all(r["task_recovered"] == "true" for r in guaranteed), [r["cell_id"] for r in guaranteed if r["task_recovered"] != "true"]
    free = [r for r in ft if r["mode"] == "free"]
    assert all(abs(float(r["locked_angle"]) - float(r["failure_angle"])) > 0 for r in free)  # braked where it swung to
    assert all(float(r["detection_delay"]) == FREE_DETECTION_DELAY for r in free)


def test_report_has_arms_by_mode_paired_on_the_same_cells(ft_campaign: Path) -> None:
    ev = json.loads((ft_campaign / "report.json").read_text())
    assert set(ev["strategies"]) == {"ft-limits/locked", "ft-limits/free", "min-norm/locked", "min-norm/free"}
    assert all(p["cells"] == 3 * 2 for p in ev["pairs"]) and len(ev["pairs"]) == 6
    e = ev["strategies"]["ft-limits/free"]
    assert e["certified_cells"] == 6 and e["guaranteed_recovered"] == e["guaranteed"] > 0
    assert "certified_cells" not in ev["strategies"]["min-norm/locked"]
    md = (ft_campaign / "report.md").read_text()
    assert "failure modes: locked, free" in md and "heatmap_ft-limits_free.png" in md
