"""Shared test helpers (imported by the test modules as ``from conftest import ...``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
"""The repository's top folder."""
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"
PKG = ROOT / "ftcontrol"
MENAGERIE_IIWA = ROOT.parent / "shared" / "menagerie" / "kuka_iiwa_14" / "scene.xml"
"""The third-party Menagerie iiwa beside the checkout (tests that use it skip when absent)."""
PLANAR3R = MODELS / "planar3r.xml"


def write_planar3r_scenario(
    tmp_path: Path,
    *,
    name: str = "p3",
    duration: float = 1.0,
    noise: float | None = None,
    failure_time: float | None = None,
) -> Path:
    """A short planar 3R line scenario file (model by absolute path); ``noise`` adds seeded
    start-pose noise, ``failure_time`` a lock of ``j1`` at that time."""
    text = f"""
name = "{name}"
[model]
path = "{PLANAR3R.as_posix()}"
site = "ee"
task = "planar-xy"
[path]
type = "line"
duration = {duration}
offset = [-0.1, 0.1, 0.0]
settle = 0.2
[initial]
mode = "q"
q = [0.0, 1.5, -1.0]
"""
    if noise is not None:
        text += f"noise = {noise}\n"
    if failure_time is not None:
        text += f'[[failures]]\njoint = "j1"\ntime = {failure_time}\n'
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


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
