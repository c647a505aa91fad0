"""Damage a campaign's ``results.csv`` in every way of issue 8 and resume to exactly the
rows of an undamaged run; folder lock; changed model refused; output folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import ROOT, write_planar3r_scenario
from ftcontrol.cli import main
from ftcontrol.experiments.campaign.provenance import FolderLock
from ftcontrol.experiments.campaign.store import TIMING_COLUMNS, FILE_COLUMNS, read_results, scan_results

ARGS = ["--strategies", "min-norm", "--times", "2"]


def _content(out: Path) -> list[tuple[tuple[str, str], ...]]:
    rows = read_results(out / "results.csv")
    return sorted(tuple((k, v) for k, v in r.items() if k not in TIMING_COLUMNS) for r in rows)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("ref")
    sc = write_planar3r_scenario(d, duration=0.6)
    out = d / "ref"
    assert main(["campaign", str(sc), *ARGS, "--out", str(out)]) == 0
    return sc, out


def _damage(text: str, how: str) -> str:
    lines = text.splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    if how == "torn_with_newline":  # a row cut short that still ends in a newline
        return header + "".join(rows[:-1]) + rows[-1][: len(rows[-1]) // 2] + "\n"
    if how == "torn_no_newline":
        return header + "".join(rows[:-1]) + rows[-1][:-7]
    if how == "garbage":
        return header + rows[0] + "x,y,z,garbage\n" + "".join(rows[1:])
    if how == "binary":
        return header + rows[0] + "\x00\xff\xfe binary\n" + "".join(rows[1:])
    if how == "duplicated":
        return header + "".join(rows) + rows[0]
    if how == "edited_value":
        return header + rows[0].replace("true", "false", 1).replace(",0.", ",9.", 1) + "".join(rows[1:])
    if how == "no_header":
        return "".join(rows)
    if how == "deleted_row":
        return header + "".join(rows[1:])
    raise AssertionError(how)


DAMAGES = ["torn_with_newline", "torn_no_newline", "garbage", "binary", "duplicated", "edited_value", "no_header",
           "deleted_row"]


@pytest.mark.parametrize("how", DAMAGES)
def test_resume_repairs_damaged_results(reference: tuple[Path, Path], tmp_path: Path, how: str) -> None:
    sc, ref = reference
    out = tmp_path / "c"
    shutil.copytree(ref, out)
    res = out / "results.csv"
    res.write_bytes(_damage(res.read_text(encoding="utf-8"), how).encode("utf-8", "surrogateescape"))
    assert main(["campaign", str(sc), *ARGS, "--out", str(out), "--resume"]) == 0
    assert _content(out) == _content(ref)
    scan = scan_results(res)
    assert scan.clean and res.read_text().splitlines()[0] == ",".join(FILE_COLUMNS)


def test_second_campaign_on_a_locked_folder_is_refused(reference: tuple[Path, Path], tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    sc, ref = reference
    out = tmp_path / "c"
    shutil.copytree(ref, out)
    before = (out / "results.csv").read_bytes()
    with FolderLock(out):
        assert main(["campaign", str(sc), *ARGS, "--out", str(out), "--resume"]) == 2
        assert main(["campaign", str(sc), *ARGS, "--out", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("ftcontrol: error:") == 2 and "lock" in err and "Traceback" not in err
    assert (out / "results.csv").read_bytes() == before


def test_resume_refuses_a_changed_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = tmp_path / "planar3r.xml"
    shutil.copy(ROOT / "models" / "planar3r.xml", model)
    sc = write_planar3r_scenario(tmp_path, duration=0.6)
    sc.write_text(sc.read_text().replace(str((ROOT / "models" / "planar3r.xml").as_posix()), model.as_posix()))
    out = tmp_path / "c"
    assert main(["campaign", str(sc), *ARGS, "--out", str(out)]) == 0
    man = json.loads((out / "campaign.json").read_text())
    assert man["model_sha256"] and man["ftcontrol_version"] and "planar3r.xml" in man["model_files"]
    model.write_text(model.read_text().replace("<mujoco", "<!-- edited -->\n<mujoco", 1))
    capsys.readouterr()
    assert main(["campaign", str(sc), *ARGS, "--out", str(out), "--resume"]) == 2
    assert "model changed" in capsys.readouterr().err


def test_default_output_folders_are_fresh(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=0.3)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(sc), "--no-log", "--json"]) == 0
    assert main(["run", str(sc), "--no-log", "--json"]) == 0  # twice: never fails, never mixes
    runs = sorted(p for p in (tmp_path / "runs" / "p3").iterdir() if p.name != "latest")
    assert len(runs) == 2 and all((p / "summary.json").is_file() for p in runs)
    assert (tmp_path / "runs" / "p3" / "latest").resolve() == runs[-1].resolve()


@pytest.mark.parametrize("kind", ["file", "below_file", "unwritable"])
@pytest.mark.parametrize("command", ["run", "compare", "campaign", "figures"])
def test_bad_out_is_one_line_error_before_work(tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str,
                                               command: str) -> None:
    import os

    sc = write_planar3r_scenario(tmp_path, duration=0.3)
    f = tmp_path / "afile"
    f.write_text("x")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    out = {"file": f, "below_file": f / "sub", "unwritable": ro / "sub"}[kind]
    if kind == "unwritable" and os.access(ro, os.W_OK):  # root ignores permissions
        pytest.skip("running as root: permissions are not enforced")
    args = {"run": ["run", str(sc)], "compare": ["compare", str(sc)], "campaign": ["campaign", str(sc), *ARGS],
            "figures": ["figures", "--resolution", "5"]}[command]
    capsys.readouterr()
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ftcontrol: error: --out") and "Traceback" not in err
    assert f.read_text() == "x"


def test_scenario_name_cannot_escape(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for bad in ("../../x", "/abs", ".hidden", "a/b", ""):
        sc = write_planar3r_scenario(tmp_path, duration=0.3)
        sc.write_text(sc.read_text().replace('name = "p3"', f"name = {json.dumps(bad)}"))
        capsys.readouterr()
        assert main(["run", str(sc), "--no-log"]) == 2
        err = capsys.readouterr().err
        assert "name" in err and str(sc) in err and err.count("\n") == 1
    assert not (tmp_path / "runs").exists() and not (tmp_path.parent / "x").exists()
