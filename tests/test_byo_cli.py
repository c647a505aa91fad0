"""Bring-your-own-arm commands and API: ``scenario new``, ``model from-urdf``, ``analyze
--joints`` and the site's position (against the planar 3R's closed form), the slide-joint
scaling rule, the infeasibility warnings (a start in contact, a path into a joint limit),
and the top-level API's breadth."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import MODELS, PLANAR3R, ROOT, run_cli
from ftcontrol.sim.scenario import load_scenario


def _one_line_error(code: int, err: str, *words: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ftcontrol: error:"), err
    for w in words:
        assert w in lines[0], (w, lines[0])


TWO_LINK_URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.04 0.04"/></geometry></collision></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="tip"/>
  <joint name="q1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
  <joint name="q2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
  <joint name="tipj" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.4 0 0"/></joint>
</robot>
"""


def test_scenario_new_copies_a_shipped_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mine.toml"
    code, stdout, err = run_cli(capsys, "scenario", "new", "my-arm", "--from", "planar3r_hold", "-o", str(out))
    assert code == 0, err
    assert f"wrote {out}" in stdout
    sc = load_scenario(out)  # valid, and works from any folder: the model path is absolute
    assert sc.display_name == "my-arm" and sc.model_path == (MODELS / "planar3r.xml").resolve()
    shipped = tomllib.loads((ROOT / "scenarios" / "planar3r_hold.toml").read_text())
    assert tomllib.loads(out.read_text())["path"] == shipped["path"]
    before = out.read_bytes()
    code, _, err = run_cli(capsys, "scenario", "new", "my-arm", "-o", str(out))
    _one_line_error(code, err, str(out), "--force")
    assert out.read_bytes() == before  # never overwritten without --force
    code, _, err = run_cli(capsys, "scenario", "new", "x", "--from", "no_such", "-o", str(tmp_path / "x.toml"))
    _one_line_error(code, err, "no_such", "planar3r_hold")
    assert not (tmp_path / "x.toml").exists()
    code, _, err = run_cli(capsys, "scenario", "new", "my arm", "-o", str(tmp_path / "y.toml"))
    _one_line_error(code, err, "name")
    assert not (tmp_path / "y.toml").exists()


def test_model_from_urdf_writes_a_runnable_mjcf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    urdf = tmp_path / "two.urdf"
    urdf.write_text(TWO_LINK_URDF)
    out = tmp_path / "two.xml"
    code, stdout, err = run_cli(capsys, "model", "from-urdf", str(urdf), "-o", str(out), "--site", "tip")
    assert code == 0, err
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 2 and m.nsite == 1 and m.nq == 2
    d = mujoco.MjData(m)
    d.qpos[:] = [0.4, -0.7]
    mujoco.mj_kinematics(m, d)
    expect = [0.5 * math.cos(0.4) + 0.4 * math.cos(-0.3), 0.5 * math.sin(0.4) + 0.4 * math.sin(-0.3), 0.2]
    np.testing.assert_allclose(d.site_xpos[0], expect, atol=1e-6)  # XML keeps 6 digits
    code, _, err = run_cli(capsys, "model", "from-urdf", str(PLANAR3R), "-o", str(tmp_path / "x.xml"))
    _one_line_error(code, err, "not a URDF")
    assert not (tmp_path / "x.xml").exists()


def test_analyze_site_position_and_joints(capsys: pytest.CaptureFixture[str]) -> None:
    """The site's world position at ``--q`` against the unit planar 3R's closed form; ``--joints``
    picks the arm (the others stay at the keyframe)."""
    q = [0.3, 0.5, -0.4]
    code, out, err = run_cli(capsys, "analyze", "planar3r.xml", "--q", ",".join(map(str, q)), "--json")
    assert code == 0, err
    rep = json.loads(out)
    a = np.cumsum(q)
    np.testing.assert_allclose(rep["site_position"][:2], [np.cos(a).sum(), np.sin(a).sum()], atol=1e-12)
    code, out, err = run_cli(capsys, "analyze", "planar3r.xml", "--joints", "j2,j3", "--q", "0.5,-0.4", "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["joints"] == ["j2", "j3"] and rep["n"] == 2
    code, _, err = run_cli(capsys, "analyze", "planar3r.xml", "--joints", "j2,nope")
    _one_line_error(code, err, "nope", "j1, j2, j3")
    code, out, _ = run_cli(capsys, "analyze", "planar3r.xml", "--q", "0.3,0.5,-0.4")
    assert "site ee at (" in out


def test_unlimited_slide_adds_nothing_to_the_reach(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The scaling rule: a limited slide adds its travel to L, an unlimited one nothing (it
    used to add 1 m); analyze says what a slide's r_i compares."""
    from ftcontrol.core.kinematics import ArmKinematics, load_model

    def arm(slide: str) -> Path:
        p = tmp_path / "slide.xml"
        p.write_text(f"""<mujoco><worldbody><body name="cart"><joint name="s" type="slide" axis="1 0 0" {slide}/>
            <geom size="0.1" mass="5"/><body name="l1" pos="0 0 0.1"><joint name="h1" axis="0 0 1"/>
            <geom type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/><body pos="0.6 0 0"><joint name="h2" axis="0 0 1"/>
            <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/><site name="ee" pos="0.4 0 0"/></body></body></body>
            </worldbody></mujoco>""")
        return p

    kin = ArmKinematics(load_model(arm("")), "ee", "planar-xy")
    assert kin.reach == pytest.approx(0.1 + 0.6 + 0.4)  # the anchors' chain: slide to h1 (0.1 up), 0.6, 0.4
    kin = ArmKinematics(load_model(arm('range="-0.5 0.8"')), "ee", "planar-xy")
    assert kin.reach == pytest.approx(0.1 + 0.6 + 0.4 + 0.8)
    code, out, _ = run_cli(capsys, "analyze", str(arm('range="-0.5 0.8"')), "--task", "planar-xy")
    assert code == 0 and "slide joints s" in out and "--scale" in out


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_path_into_a_joint_limit_from_the_start_is_warned(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A non-redundant task (x, y, rz on the planar 3R) whose line folds j2 into its limit:
    slack solves before any failure, said in one warning naming j2's limit."""
    sc = _write(tmp_path, f"""
[model]
path = "{PLANAR3R.as_posix()}"
task = "x,y,rz"
[path]
type = "line"
duration = 1.0
offset = [0.0, -0.3, 0.0]
[initial]
q = [0.0, 2.9, 0.1]
[[failures]]
joint = "j1"
time = 1.2
""")
    code, out, err = run_cli(capsys, "run", str(sc), "--no-log", "--json", "--out", str(tmp_path / "o"))
    assert code == 0, err
    s = json.loads(out)
    assert s["slack_solves"] > 0 and len(s["warnings"]) == 1
    w = s["warnings"][0]
    assert "before any failure" in w and "j2 at its position limit" in w
    code, out, _ = run_cli(capsys, "run", str(sc), "--no-log", "--out", str(tmp_path / "o2"))
    assert "warning: the task is infeasible before any failure" in out.replace("\n", " ")


def test_start_in_contact_is_warned(tmp_path: Path) -> None:
    from ftcontrol.experiments.runner import run_scenario

    model = _write(tmp_path, """<mujoco><option timestep="0.002" integrator="implicitfast"/><worldbody>
      <geom name="block" type="box" pos="0.55 0 0" size="0.05 0.05 0.05"/>
      <body name="link1"><joint name="j1" axis="0 0 1" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03" mass="1"/>
        <body name="link2" pos="1 0 0"><joint name="j2" axis="0 0 1" damping="0.1"/>
          <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03" mass="1" contype="0" conaffinity="0"/>
          <site name="ee" pos="1 0 0"/></body></body></worldbody>
      <actuator><position joint="j1" kp="2000" kv="60"/><position joint="j2" kp="2000" kv="60"/></actuator>
      </mujoco>""", "blocked.xml")
    sc = load_scenario(_write(tmp_path, f"""
[model]
path = "{model.as_posix()}"
task = "planar-xy"
[path]
type = "hold"
duration = 0.2
[initial]
q = [0.0, 0.5]
"""))
    s = run_scenario(sc, log=False).summary
    assert any("in contact: link1 and world penetrate by" in w for w in s["warnings"]), s["warnings"]
    depth = float(s["warnings"][0].split("penetrate by ")[1].split(" mm")[0])
    assert depth == pytest.approx(80.0, abs=1.0)  # capsule radius 0.03 + half the block 0.05 at its centre


def test_top_level_api_breadth() -> None:
    import ftcontrol

    for name in ("shipped_model", "shipped_scenario", "read_series", "load_model", "run_scenario"):
        assert name in ftcontrol.__all__ and callable(getattr(ftcontrol, name))
    assert ftcontrol.load_model("kuka_iiwa14.xml").nq == 7
    assert ftcontrol.shipped_scenario("planar3r_hold").is_file()
