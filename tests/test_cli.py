"""The ``ftcontrol`` command line: help, analyze (paper values), model from-dh, figures,
run, and one-line errors with exit status 2."""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ftcontrol import cli
from conftest import ROOT

MODELS = ROOT / "models"
SUBCOMMANDS = [["analyze"], ["run"], ["compare"], ["campaign"], ["figures"], ["model"], ["model", "from-dh"]]
ANALYZE_KEYS = {"joints", "w", "r", "w_reduced", "rank", "redundancy", "intolerant", "scale"}


def ftcontrol(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "ftcontrol.cli", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )


def run_main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    try:
        code = cli.main(list(args))
    except SystemExit as exc:  # argparse --help / usage errors
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def analyze_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    code, out, err = run_main(capsys, "analyze", *args, "--json")
    assert code == 0, err
    return json.loads(out)


def brute_set_r(J: np.ndarray, F: tuple[int, ...]) -> float:
    """r_F = w(FJ) / w(J) by determinants."""
    FJ = np.delete(J, list(F), axis=1)
    return math.sqrt(max(float(np.linalg.det(FJ @ FJ.T)), 0.0) / float(np.linalg.det(J @ J.T)))


# ---------------------------------------------------------------------- help
def test_top_level_help_subprocess() -> None:
    res = ftcontrol("--help")
    assert res.returncode == 0
    for sub in ("analyze", "run", "compare", "campaign", "figures", "model"):
        assert sub in res.stdout


@pytest.mark.parametrize("sub", SUBCOMMANDS, ids=["-".join(s) for s in SUBCOMMANDS])
def test_subcommand_help(sub: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_main(capsys, *sub, "--help")
    assert code == 0
    assert "usage:" in out


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_main(capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------- analyze
def test_analyze_planar3r_base_configuration(capsys: pytest.CaptureFixture[str]) -> None:
    """t2 = t3 = 2 pi / 3 puts the end effector on the base: r = (1, 0, 0) (paper, Section IV)."""
    rep = analyze_json(capsys, str(MODELS / "planar3r.xml"), "--task", "planar-xy", "--q", "0,2.0943951,2.0943951")
    assert ANALYZE_KEYS <= set(rep)
    np.testing.assert_allclose(rep["r"], [1.0, 0.0, 0.0], atol=1e-6)
    assert rep["intolerant"] == ["j2", "j3"]
    assert rep["joints"] == ["j1", "j2", "j3"]
    assert rep["rank"] == 2 and rep["redundancy"] == 1
    assert rep["scale"] == pytest.approx(3.0)  # reach of three unit links
    np.testing.assert_allclose(rep["w_reduced"], np.asarray(rep["r"]) * rep["w"], atol=1e-12)


def test_analyze_planar3r_optimal_line(capsys: pytest.CaptureFixture[str]) -> None:
    """On t2 + t3 = pi every r_i = 1/sqrt(3)."""
    rep = analyze_json(capsys, str(MODELS / "planar3r.xml"), "--task", "planar-xy", "--q", "0.3,1.2,1.9415926535897931")
    np.testing.assert_allclose(rep["r"], [1 / math.sqrt(3)] * 3, atol=1e-6)
    assert rep["intolerant"] == []


def test_analyze_eq25_jacobian(capsys: pytest.CaptureFixture[str]) -> None:
    rep = analyze_json(capsys, "--jacobian", "1,0,-1,0;0,1,0,-1", "--failures", "2")
    assert ANALYZE_KEYS | {"sets", "worst_set"} <= set(rep)
    np.testing.assert_allclose(rep["r"], [1 / math.sqrt(2)] * 4, atol=1e-12)
    assert rep["rank"] == 2 and rep["redundancy"] == 2 and rep["intolerant"] == []
    assert rep["joints"] == ["j1", "j2", "j3", "j4"]
    sets = {tuple(s["joints"]): s["r"] for s in rep["sets"]}
    assert set(sets) == {(f"j{i + 1}", f"j{j + 1}") for i, j in itertools.combinations(range(4), 2)}
    for key, r in sets.items():
        expected = 0.0 if key in {("j1", "j3"), ("j2", "j4")} else 0.5
        assert r == pytest.approx(expected, abs=1e-12), key
    assert rep["worst_set"]["r"] == pytest.approx(0.0, abs=1e-12)
    assert tuple(rep["worst_set"]["joints"]) in {("j1", "j3"), ("j2", "j4")}


def test_analyze_eq31_jacobian(capsys: pytest.CaptureFixture[str]) -> None:
    s = 1 / math.sqrt(2)
    text = f"1,{s!r},0,{-s!r};0,{s!r},1,{s!r}"
    rep = analyze_json(capsys, "--jacobian", text, "--failures", "2")
    np.testing.assert_allclose(rep["r"], [s] * 4, atol=1e-12)
    J = np.array([[1, s, 0, -s], [0, s, 1, s]])
    for item in rep["sets"]:
        F = tuple(int(j[1:]) - 1 for j in item["joints"])
        expected = 0.5 if F in {(0, 2), (1, 3)} else 1 / (2 * math.sqrt(2))
        assert item["r"] == pytest.approx(expected, abs=1e-12)
        assert item["r"] == pytest.approx(brute_set_r(J, F), abs=1e-12)
    assert rep["worst_set"]["r"] == pytest.approx(1 / (2 * math.sqrt(2)), abs=1e-12)
    # Cauchy-Binet: the squares over all (n - m)-sets sum to one
    assert sum(item["r"] ** 2 for item in rep["sets"]) == pytest.approx(1.0, abs=1e-12)


def test_analyze_table_mode_prints_joint_names(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_main(capsys, "analyze", str(MODELS / "kuka_iiwa14.xml"), "--task", "pose")
    assert code == 0
    for j in range(1, 8):
        assert f"j{j}" in out
    assert "intolerant" in out
    code, out, _ = run_main(capsys, "analyze", "--jacobian", "1,0,-1,0;0,1,0,-1", "--failures", "2")
    assert code == 0 and "j1,j3" in out


# ---------------------------------------------------------------------- bad input
def _one_line_error(code: int, err: str, *words: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ftcontrol: error:")
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_malformed_jacobian_subprocess() -> None:
    res = ftcontrol("analyze", "--jacobian", "1,0,x;0,1")
    _one_line_error(res.returncode, res.stderr, "--jacobian")
    assert res.stdout == ""


def test_broken_model_subprocess(tmp_path: Path) -> None:
    bad = tmp_path / "broken.xml"
    bad.write_text('<mujoco><worldbody><body name="b"><joint type="hinge"/></body>\n')
    res = ftcontrol("analyze", str(bad))
    _one_line_error(res.returncode, res.stderr, str(bad))


def test_dh_missing_column_subprocess(tmp_path: Path) -> None:
    table = tmp_path / "missing.csv"
    table.write_text("a,d,alpha\n0,0.3,1.5707963\n0,0,0\n")
    res = ftcontrol("model", "from-dh", str(table), "-o", str(tmp_path / "x.xml"))
    _one_line_error(res.returncode, res.stderr, str(table), "theta")
    assert not (tmp_path / "x.xml").exists()


@pytest.mark.parametrize(
    "args,words",
    [
        (["analyze", "--jacobian", "1,0;0"], ["--jacobian"]),
        (["analyze", "--jacobian", "1,nan;0,1"], ["--jacobian"]),
        (["analyze", "--jacobian", ";"], ["--jacobian"]),
        (["analyze", str(MODELS / "planar3r.xml"), "--task", "planar-xy", "--q", "0,1"], ["--q", "3"]),
        (["analyze", str(MODELS / "planar3r.xml"), "--task", "planar-xy", "--q", "0,1,zz"], ["--q"]),
        (["analyze", str(MODELS / "planar3r.xml"), "--site", "tool0"], ["tool0", "ee"]),
        (["analyze", "does_not_exist.xml"], ["does_not_exist.xml"]),
        (["analyze", str(MODELS / "planar3r.xml"), "--task", "planar-xy", "--scale", "-1"], ["--scale"]),
        (["analyze", "--jacobian", "1,0,-1,0;0,1,0,-1", "--failures", "9"], ["--failures"]),
        (["analyze"], ["--jacobian"]),
        (["run", "no_such_scenario.toml"], ["no_such_scenario.toml"]),
        (["figures", "--resolution", "1"], ["--resolution"]),
    ],
)
def test_bad_input_one_line_exit_2(args: list[str], words: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_main(capsys, *args)
    _one_line_error(code, err, *words)
    assert out == ""


def test_broken_model_in_process(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "nojoint.xml"
    bad.write_text('<mujoco><worldbody><body name="b"><geom size="0.1" type="sphrere"/></body></worldbody></mujoco>')
    code, _, err = run_main(capsys, "analyze", str(bad))
    _one_line_error(code, err, str(bad))


@pytest.mark.parametrize(
    "text,words",
    [
        ("a,d,alpha\n0,0.3,1.57\n", ["theta"]),
        ("a,d,alpha,theta\n0,x,1.57,0\n0,0,0,0\n", ["'d'", "x"]),
        ("a,d,alpha,theta\n0,0.3,1.57,0\n0,0.2,abc,0\n", ["alpha", "abc"]),
    ],
    ids=["missing-column", "non-number-d", "non-number-alpha"],
)
def test_bad_dh_table(text: str, words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    table = tmp_path / "t.csv"
    table.write_text(text)
    code, _, err = run_main(capsys, "model", "from-dh", str(table), "-o", str(tmp_path / "x.xml"))
    _one_line_error(code, err, str(table), *words)
    assert not (tmp_path / "x.xml").exists()


# ---------------------------------------------------------------------- model from-dh / figures / run
def test_model_from_dh_compiles(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.xml"
    code, stdout, err = run_main(capsys, "model", "from-dh", str(MODELS / "dh" / "kuka_iiwa14_dh.csv"), "-o", str(out))
    assert code == 0, err
    assert out.is_file() and str(out) in stdout
    model = mujoco.MjModel.from_xml_path(str(out))
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == 7
    # the header says: at q = 0 the flange is at z = 1.306 m, straight up
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    assert sid >= 0
    np.testing.assert_allclose(d.site_xpos[sid], [0.0, 0.0, 1.306], atol=1e-3)
    # and it analyzes like any other model
    # (q = 0 is singular: straight up; a bent configuration has full rank)
    code, stdout, _ = run_main(capsys, "analyze", str(out), "--task", "position", "--q", "0.1,0.5,0.2,-1.0,0.3,0.8,0", "--json")
    assert code == 0
    rep = json.loads(stdout)
    assert rep["rank"] == 3 and rep["redundancy"] == 4
    assert sum(r * r for r in rep["r"]) == pytest.approx(4.0, abs=1e-9)  # Theorem 2


def test_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_main(capsys, "figures", "--out", str(tmp_path), "--resolution", "41")
    assert code == 0, err
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 2
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    csvs = list(tmp_path.glob("*.csv"))
    assert len(csvs) == 1
    with csvs[0].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 41 * 41
    assert {"t2", "t3", "min_w", "min_r"} <= set(rows[0])
    min_r = np.array([float(r["min_r"]) for r in rows])
    assert np.all(min_r >= -1e-12) and np.max(min_r) <= 1 / math.sqrt(3) + 1e-9
    # on the optimal line t2 + t3 = 0 (non-singular points) min r_i = 1/sqrt(3)
    for r in rows:
        t2, t3 = float(r["t2"]), float(r["t3"])
        if abs(t2 + t3) < 1e-9 and 0.5 < abs(t3) < 2.5:
            assert float(r["min_r"]) == pytest.approx(1 / math.sqrt(3), abs=1e-6)


def test_run_json_no_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (ROOT / "scenarios" / "planar3r_hold.toml").read_text()
    text = text.replace('"../models/planar3r.xml"', json.dumps(str(MODELS / "planar3r.xml"))).replace(
        "duration = 4.0", "duration = 0.5"
    )
    sc = tmp_path / "short.toml"
    sc.write_text(text)
    out = tmp_path / "out"
    code, stdout, err = run_main(capsys, "run", str(sc), "--no-log", "--json", "--out", str(out))
    assert code == 0, err
    s = json.loads(stdout)
    assert s["complete"] is True and s["control_steps"] == 50
    assert s["strategy"] == "relative-maximin"
    assert (out / "summary.json").is_file() and not (out / "run.rrd").exists()
    code, stdout, err = run_main(capsys, "run", str(sc), "--no-log", "--json", "--out", str(out), "--strategy", "min-norm")
    assert code == 2 and "already holds results" in err and stdout == ""  # an --out holding results is refused
    code, stdout, _ = run_main(capsys, "run", str(sc), "--no-log", "--json", "--out", str(out), "--strategy", "min-norm",
                               "--force")
    assert code == 0 and json.loads(stdout)["strategy"] == "min-norm"
    code, _, err = run_main(capsys, "run", str(sc), "--no-log", "--out", str(tmp_path / "o2"), "--strategy", "bogus")
    _one_line_error(code, err, "--strategy", "bogus")
    assert not (tmp_path / "o2").exists()


def test_a_logged_run_records_in_its_own_process(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``ftcontrol run`` records on its own thread: no helper process, no shared memory; the
    file holds every step."""
    from ftcontrol.io.rerun_read import read_series

    text = (ROOT / "scenarios" / "planar3r_hold.toml").read_text()
    sc = tmp_path / "short.toml"
    sc.write_text(text.replace('"../models/planar3r.xml"', json.dumps(str(MODELS / "planar3r.xml"))).replace(
        "duration = 4.0", "duration = 0.5"))
    children = _children()
    code, stdout, err = run_main(capsys, "run", str(sc), "--json", "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert _children() == children  # no process started
    assert not [link for link in _fds() if "memfd:" in link]  # no shared memory
    t, w = read_series(tmp_path / "out" / "run.rrd", "measures/w")
    assert t.size == json.loads(stdout)["control_steps"] == 50 and np.all(np.isfinite(w))
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".ftcontrol-output", ".lock", "run.rrd", "summary.json"]


def _fds() -> list[str]:
    """What this process's open file descriptors point to."""
    out = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.append(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return out


def _children() -> set[int]:
    """This process's child processes (Linux ``/proc``)."""
    out = set()
    for task in os.listdir("/proc/self/task"):
        try:
            out |= {int(p) for p in open(f"/proc/self/task/{task}/children").read().split()}
        except OSError:
            pass
    return out
