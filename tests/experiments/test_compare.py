"""Tests of ``ftcontrol compare`` (planar 3R, short path)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from ftcontrol.cli import main
from ftcontrol.experiments.compare import compare_strategies
from ftcontrol.errors import InputError
from ftcontrol.sim.scenario import load_scenario
from conftest import snapshot, write_planar3r_scenario




def _scenario(tmp_path: Path, duration: float = 1.0, failure: bool = True) -> Path:
    """A short planar 3R scenario file, with a lock of j1 at 0.5 s unless ``failure`` is False."""
    return write_planar3r_scenario(tmp_path, duration=duration, failure_time=0.5 if failure else None)


_snapshot = snapshot


def test_compare_writes_table_plots_recordings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = _scenario(tmp_path)
    out = tmp_path / "cmp"
    rc = main(["compare", str(sc), "--strategies", "min-norm,relative-maximin", "--out", str(out)])
    assert rc == 0
    for f in ("summary.csv", "summary.md", "min_r.png", "w.png", "tracking_error.png"):
        assert (out / f).stat().st_size > 0, f
    for s in ("min-norm", "relative-maximin"):
        assert (out / s / "run.rrd").stat().st_size > 0
        assert (out / s / "summary.json").is_file()
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["strategy"] for r in rows] == ["min-norm", "relative-maximin"]
    assert rows[0]["failed_joint_r_at_failure"] != ""
    assert "relative-maximin" in (out / "summary.md").read_text()
    text = capsys.readouterr().out
    assert "rerun " in text and "run.rrd" in text


def test_compare_library_all_skips_pairwise(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sc = load_scenario(_scenario(tmp_path, duration=0.5, failure=False))
    from ftcontrol.experiments import compare

    # 'all' skips pairwise-maximin (one degree of redundancy) with a note
    names = compare.resolve_strategies(sc, None)
    assert "pairwise-maximin" not in names
    assert "skipping pairwise-maximin" in capsys.readouterr().out
    rows = compare_strategies(sc, ["min-norm", "weighted-sum"], tmp_path / "o", log=False, workers=2, show=False)
    assert len(rows) == 2
    assert not (tmp_path / "o" / "min-norm" / "run.rrd").exists()
    assert (tmp_path / "o" / "min-norm" / "summary.json").exists()


@pytest.mark.parametrize(
    "strategies", ["pairwise-maximin", "nope", "min-norm,bogus", ""],
)
def test_compare_bad_strategies(tmp_path: Path, strategies: str, capsys: pytest.CaptureFixture[str]) -> None:
    sc = _scenario(tmp_path)
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "keep.txt").write_text("keep")
    before = _snapshot(out)
    rc = main(["compare", str(sc), "--strategies", strategies, "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err
    if strategies in ("nope", "min-norm,bogus"):
        assert "valid:" in err and "relative-maximin" in err
    assert _snapshot(out) == before


def test_compare_explicit_pairwise_is_input_error(tmp_path: Path) -> None:
    sc = load_scenario(_scenario(tmp_path))
    with pytest.raises(InputError, match="pairwise-maximin"):
        compare_strategies(sc, ["pairwise-maximin"], tmp_path / "x", show=False)
    assert not (tmp_path / "x").exists()
