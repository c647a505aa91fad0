"""Terminal tables and numbers for reading (ftcontrol.io.console, ftcontrol.io.analysis)."""

from __future__ import annotations

import json

import pytest
from rich.console import Console

from conftest import MODELS
from ftcontrol.cli import main
from ftcontrol.control.strategies import strategy_names
from ftcontrol.experiments.compare_plots import COMPARE_COLUMNS
from ftcontrol.io.console import Column, fmt_number, print_table, split_columns


@pytest.mark.parametrize("x, text", [(1.388e-17, "0"), (-3e-13, "0"), (None, "-"), (float("nan"), "-"), (True, "yes"),
                                     (7, "7"), (0.123456, "0.123"), (12.3456, "12.3"), (2.5e-5, "2.50e-05")])
def test_fmt_number_rounds_for_reading(x: object, text: str) -> None:
    assert fmt_number(x) == text


def test_split_columns_keeps_key_column_and_fits() -> None:
    groups = split_columns([20, 30, 30, 30, 30], [True, False, False, False, False], 100)
    assert all(g[0] == 0 for g in groups)
    assert all(20 + sum(30 for _ in g[1:]) + 1 <= 100 for g in groups)
    assert sorted(i for g in groups for i in g[1:]) == [1, 2, 3, 4]


def test_compare_table_fits_100_columns_with_every_name_whole() -> None:
    """Nine strategies and every column: no line over 100 characters, no name cut, a legend."""
    rows = [{c.key: 0.123456 for c in COMPARE_COLUMNS} | {"strategy": s, "task_completed": True, "slack_solves": 3,
                                                          "joint_limit_steps": 0} for s in strategy_names()]
    con = Console(width=100, record=True, force_terminal=False)
    print_table("t", COMPARE_COLUMNS, rows, con=con)
    text = con.export_text()
    assert max(len(line) for line in text.splitlines()) <= 100
    for s in strategy_names():
        assert text.count(s) >= 2  # repeated in each column group, never shortened
    assert "…" not in text
    for c in COMPARE_COLUMNS[1:]:
        assert f"{c.short}:" in text  # the legend spells out every short header


def test_print_table_zero_and_markup() -> None:
    con = Console(width=100, record=True)
    print_table("t", [Column("a", "a", key_column=True, fmt=str), Column("v", "v", "value")], [{"a": "x", "v": 1.388e-17}], con=con)
    text = con.export_text()
    assert "1.388e-17" not in text and " 0 " in text


def analyze(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    code = main(["analyze", *args])
    return code, capsys.readouterr().out


def test_planar_models_declare_planar_xy(capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("planar3r.xml", "planar4r.xml"):
        code, out = analyze(capsys, str(MODELS / name), "--json")
        rep = json.loads(out)
        assert code == 0 and rep["m"] == 2 and rep["intolerant"] == [] and not rep["singular"]
    code, out = analyze(capsys, str(MODELS / "planar3r.xml"))
    assert "task planar-xy, declared by the model" in out


def test_singular_configuration_is_flagged(capsys: pytest.CaptureFixture[str]) -> None:
    # planar 3R stretched out (q = 0): the x-y Jacobian has rank 1 < 2
    code, out = analyze(capsys, str(MODELS / "planar3r.xml"), "--q", "0,0,0")
    assert code == 0 and "singular configuration (rank 1 < 2 task rows)" in out and "constrained" in out


def test_zero_worst_case_is_explained(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = analyze(capsys, str(MODELS / "kuka_iiwa14.xml"), "--failures", "2")
    assert code == 0 and "every one of the 21 sets has r_F = 0" in out and "redundancy" in out
    assert "j1,j2" not in out  # no list of 21 zeros


def test_undeclared_model_gets_a_task_hint(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    src = (MODELS / "planar3r.xml").read_text().replace('<text name="ftcontrol_task" data="planar-xy"/>', "")
    p = tmp_path / "p3.xml"
    p.write_text(src)
    code, out = analyze(capsys, str(p))
    assert code == 0 and "--task position or planar-xy" in out
