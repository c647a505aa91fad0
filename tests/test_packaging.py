"""Packaging: the wheel carries models/ and scenarios/, and ftcontrol.resources finds them.

The wheel is built from this checkout once per session (a few seconds; ``pip wheel`` with
hatchling, the build backend of pyproject.toml). The tests then check its file list against
the checkout's folders, and run the command line from the unpacked wheel, outside the
checkout, the way a regular ``pip install`` lays it out.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from ftcontrol import resources
from ftcontrol.cli import main
from ftcontrol.errors import ModelError, ScenarioError
from ftcontrol.sim.scenario import SCENARIO_DIR, default_scenario_path, load_scenario
from conftest import ROOT

DATA_DIRS = ("models", "scenarios")
MENAGERIE = "menagerie_iiwa_circle.toml"  # references ../../shared/menagerie, not shipped


def _checkout_files(folder: str) -> list[str]:
    base = ROOT / folder
    return sorted(
        p.relative_to(base).as_posix() for p in base.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and not p.name.startswith(".")
    )


@pytest.fixture(scope="session")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from the checkout (without build isolation when hatchling is importable)."""
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)]
    if importlib.util.find_spec("hatchling") is not None:
        cmd.insert(4, "--no-build-isolation")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (whl,) = out.glob("ftcontrol-*.whl")
    return whl


@pytest.fixture(scope="session")
def unpacked(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel unpacked into a site-packages-like folder (what ``pip install`` writes)."""
    site = tmp_path_factory.mktemp("site")
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    return site


# ---------------------------------------------------------------------- the wheel's contents
@pytest.mark.slow
@pytest.mark.parametrize("folder", DATA_DIRS)
def test_wheel_carries_every_data_file(wheel: Path, folder: str) -> None:
    expected = _checkout_files(folder)
    assert expected, f"{folder}/ is empty"
    prefix = f"ftcontrol/{folder}/"
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        got = sorted(n[len(prefix):] for n in names if n.startswith(prefix) and not n.endswith("/"))
        assert got == expected
        for rel in expected:  # byte-identical copies
            assert zf.read(prefix + rel) == (ROOT / folder / rel).read_bytes(), rel
    if folder == "models":
        assert any(rel.startswith("dh/") and rel.endswith(".csv") for rel in got)


@pytest.mark.slow
def test_wheel_carries_every_module_and_the_entry_point(wheel: Path) -> None:
    src = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "ftcontrol").rglob("*.py") if "__pycache__" not in p.parts)
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        assert set(src) <= names, sorted(set(src) - names)
        assert "ftcontrol/py.typed" in names
        assert not any(n.startswith(("models/", "scenarios/", "tests/")) for n in names)  # nothing at the top
        (ep,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
        assert "ftcontrol = ftcontrol.cli:main" in zf.read(ep).decode()


def _run_installed(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m ftcontrol.cli ARGS`` with only the unpacked wheel (not the checkout) on the path."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    return subprocess.run([sys.executable, "-m", "ftcontrol.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=180)


@pytest.mark.slow
def test_installed_wheel_finds_its_data_outside_the_checkout(unpacked: Path, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(unpacked)
    code = "import ftcontrol.resources as r; print(r.model_dir()); print(r.scenario_dir())"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    mdir, sdir = (Path(line) for line in proc.stdout.split())
    assert mdir == unpacked / "ftcontrol" / "models"
    assert sdir == unpacked / "ftcontrol" / "scenarios"

    run = _run_installed(unpacked, tmp_path, "run", "planar3r_hold", "--no-log", "--json", "--out", str(tmp_path / "r"))
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "r" / "summary.json").is_file()
    ana = _run_installed(unpacked, tmp_path, "analyze", "kuka_iiwa14.xml", "--json")
    assert ana.returncode == 0, ana.stderr
    assert str(unpacked / "ftcontrol" / "models" / "kuka_iiwa14.xml") in ana.stdout


# ---------------------------------------------------------------------- resources (source checkout)
def test_resources_list_the_checkout_folders() -> None:
    assert resources.model_dir() == ROOT / "models"
    assert resources.scenario_dir() == ROOT / "scenarios"
    assert resources.shipped_files() == {f: _checkout_files(f) for f in DATA_DIRS}
    assert resources.shipped_models() == sorted(p.name for p in (ROOT / "models").glob("*.xml"))
    assert resources.shipped_scenarios() == sorted(p.name for p in (ROOT / "scenarios").glob("*.toml"))
    assert resources.shipped_dh_tables() == sorted(f"dh/{p.name}" for p in (ROOT / "models" / "dh").glob("*.csv"))
    assert SCENARIO_DIR == resources.scenario_dir()
    assert default_scenario_path() == resources.default_scenario() == ROOT / "scenarios" / "iiwa_pose_circle.toml"


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "models").glob("*.xml")))
def test_every_shipped_model_is_found_by_name(name: str) -> None:
    assert resources.shipped_model(name) == ROOT / "models" / name
    assert resources.shipped_model(name.removesuffix(".xml")) == ROOT / "models" / name


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "scenarios").glob("*.toml")))
def test_every_shipped_scenario_is_found_and_its_model_resolves(name: str) -> None:
    path = resources.shipped_scenario(name)
    assert path == resources.shipped_scenario(name.removesuffix(".toml")) == ROOT / "scenarios" / name
    sc = load_scenario(path)
    if name == MENAGERIE:
        assert sc.model_path.resolve() == (ROOT.parent / "shared" / "menagerie" / "kuka_iiwa_14" / "scene.xml").resolve()
    else:
        assert sc.model_path.is_file(), sc.model_path
        assert sc.model_path.resolve().parent == ROOT / "models"


def test_menagerie_scenario_without_menagerie_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A copy two folders deep, so that its ../../shared/menagerie does not exist.
    copy = tmp_path / "a" / "b" / MENAGERIE
    copy.parent.mkdir(parents=True)
    shutil.copy(ROOT / "scenarios" / MENAGERIE, copy)
    code = main(["run", str(copy), "--no-log", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert "[model].path" in err and "does not exist" in err and "menagerie" in err
    assert not (tmp_path / "r").exists()


# ---------------------------------------------------------------------- path or shipped name
def test_resolve_scenario_by_name_from_anywhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    want = ROOT / "scenarios" / "planar3r_hold.toml"
    for arg in ("planar3r_hold", "planar3r_hold.toml", "scenarios/planar3r_hold.toml"):
        assert resources.resolve_scenario(arg) == want
    assert resources.resolve_scenario(None) == resources.default_scenario()


def test_an_existing_path_wins_over_a_shipped_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "planar3r_hold.toml").write_text("# mine\n")
    (tmp_path / "kuka_iiwa14.xml").write_text("<mujoco/>\n")
    assert resources.resolve_scenario("planar3r_hold.toml") == Path("planar3r_hold.toml")
    assert resources.resolve_scenario("planar3r_hold") == ROOT / "scenarios" / "planar3r_hold.toml"  # no such file here
    assert resources.resolve_model("kuka_iiwa14.xml") == Path("kuka_iiwa14.xml")


def test_unknown_names_are_one_line_errors_listing_the_shipped_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as exc:
        resources.resolve_scenario("no_such_scenario")
    msg = str(exc.value)
    assert msg.startswith("no_such_scenario: ") and "\n" not in msg
    assert str(tmp_path / "no_such_scenario") in msg and str(ROOT / "scenarios") in msg
    assert all(n.removesuffix(".toml") in msg for n in resources.shipped_scenarios())
    with pytest.raises(ModelError) as exc2:
        resources.resolve_model("no_such_arm.xml")
    assert "no_such_arm.xml" in str(exc2.value) and "kuka_iiwa14" in str(exc2.value)
    with pytest.raises(ModelError):
        resources.shipped_model("../scenarios/planar3r_hold.toml")  # only listed names, no path tricks


def test_cli_run_and_analyze_take_shipped_names(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["analyze", "kuka_iiwa14.xml", "--json"]) == 0
    assert str(ROOT / "models" / "kuka_iiwa14.xml") in capsys.readouterr().out
    assert main(["analyze", "planar3r", "--json"]) == 0
    capsys.readouterr()
    assert main(["run", "planar3r_hold", "--no-log", "--json", "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "summary.json").is_file()
    capsys.readouterr()

    for argv, words in ((["run", "nosuch"], ["nosuch", "planar3r_hold", "iiwa_pose_circle"]),
                        (["analyze", "nosuch.xml"], ["nosuch.xml", "kuka_iiwa14", "planar4r"])):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("ftcontrol: error: ")
        assert "Traceback" not in err
        assert all(w in err for w in words), err
