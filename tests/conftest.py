"""Shared test helpers (imported by the test modules as ``from conftest import ...``)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import harness

ROOT = Path(__file__).resolve().parents[1]
"""The repository's top folder."""
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"
PKG = ROOT / "ftcontrol"
MENAGERIE_IIWA = ROOT.parent / "shared" / "menagerie" / "kuka_iiwa_14" / "scene.xml"
"""The third-party Menagerie iiwa beside the checkout (tests that use it skip when absent)."""
PLANAR3R = harness.PLANAR3R


def write_planar3r_scenario(
    tmp_path: Path,
    *,
    name: str = "p3",
    duration: float = 1.0,
    noise: float | None = None,
    failure_time: float | None = None,
) -> Path:
    """A short planar 3R line scenario file (model by absolute path; :mod:`harness`);
    ``noise`` adds seeded start-pose noise, ``failure_time`` a lock of ``j1`` at that time."""
    failures = [] if failure_time is None else [("j1", failure_time)]
    return harness.write_planar3r_scenario(tmp_path, name=name, duration=duration, noise=noise, failures=failures)


def run_cli(capsys: Any, *args: str) -> tuple[int, str, str]:
    """``ftcontrol ARGS`` in this process (``ftcontrol.cli.main``): exit status, stdout, stderr
    (``capsys``: pytest's capture fixture); a usage error's or ``--help``'s SystemExit is
    its status."""
    from ftcontrol import cli

    try:
        code = cli.main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def snapshot(d: Path) -> dict[str, bytes]:
    """Every file below ``d`` (relative path -> bytes); empty if ``d`` does not exist."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()} if d.exists() else {}


def mod_dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Modified (Craig) DH transform ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``, written out in closed
    form (an independent oracle for the DH builder and the Panda model)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ]
    )


UNSTABLE_ARM_XML = """<mujoco model="unstable3r">
  <!-- A planar 3R arm whose physics really diverges: stiff position servos (kp = 1e7 N m/rad,
       no damping, no force limit) on light links, integrated by explicit Euler at a 10 ms
       step. The servo's natural frequency sqrt(kp / I) is thousands of rad/s, so omega h >> 2
       and every step multiplies a joint's error: MuJoCo's QACC check fires within a few steps. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler"/>
  <default>
    <joint type="hinge" axis="0 0 1" range="-2.9670597 2.9670597"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="link1">
      <joint name="j1"/>
      <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
      <body name="link2" pos="1 0 0">
        <joint name="j2"/>
        <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
        <body name="link3" pos="1 0 0">
          <joint name="j3"/>
          <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
          <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
          <site name="ee" pos="1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="j1" kp="1e7" ctrlrange="-2.9670597 2.9670597"/>
    <position joint="j2" kp="1e7" ctrlrange="-2.9670597 2.9670597"/>
    <position joint="j3" kp="1e7" ctrlrange="-2.9670597 2.9670597"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 1.570796 -1.570796" ctrl="0 1.570796 -1.570796"/>
  </keyframe>
</mujoco>
"""
"""An arm whose MuJoCo physics diverges (see its comment)."""


def write_unstable_scenario(tmp_path: Path, *, name: str = "unstable", failure_time: float | None = None) -> Path:
    """A scenario on :data:`UNSTABLE_ARM_XML` (written beside it): a short line, 50 Hz."""
    (tmp_path / "unstable3r.xml").write_text(UNSTABLE_ARM_XML)
    text = f"""name = "{name}"
[model]
path = "unstable3r.xml"
task = "planar-xy"
[path]
type = "line"
duration = 1.0
offset = [-0.1, 0.1, 0.0]
[controller]
rate = 50.0
"""
    if failure_time is not None:
        text += f'[[failures]]\njoint = "j1"\ntime = {failure_time}\n'
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p
