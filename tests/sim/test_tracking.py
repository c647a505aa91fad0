"""The physics tracks the command: before any failure the end effector stays within 1 mm of
the target on every shipped scenario (and within 0.5 mm on the planar 3R hold, where the
self-motion starts at full speed), measured in the MuJoCo physics, not the kinematic model."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import MENAGERIE_IIWA, SCENARIOS
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

SHIPPED = sorted(p for p in SCENARIOS.glob("*.toml") if p.stem != "menagerie_iiwa_circle")


def _pre_failure_max(path: object, seed: int | None = None) -> float:
    sc = load_scenario(path)  # type: ignore[arg-type]
    if seed is not None:
        sc = sc.with_overrides(seed=seed)
    rec = build_simulation(sc).run()
    t, e = rec.t[: rec.size], rec.pos_err[: rec.size]
    first = min((f.time for f in rec.failures), default=np.inf)
    return float(e[t < first].max())


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_pre_failure_tracking_within_a_millimetre(path: object) -> None:
    assert _pre_failure_max(path) < 1e-3


@pytest.mark.parametrize("seed", [1, 2])
def test_campaign_start_noise_keeps_tracking_within_a_millimetre(seed: int) -> None:
    assert _pre_failure_max(SCENARIOS / "campaign_planar3r.toml", seed) < 1e-3
    assert _pre_failure_max(SCENARIOS / "campaign_iiwa.toml", seed) < 1e-3


def test_planar3r_hold_within_half_a_millimetre() -> None:
    assert _pre_failure_max(SCENARIOS / "planar3r_hold.toml") < 0.5e-3


@pytest.mark.skipif(not MENAGERIE_IIWA.is_file(), reason="../shared/menagerie is absent")
def test_third_party_menagerie_arm_within_a_millimetre() -> None:
    assert _pre_failure_max(SCENARIOS / "menagerie_iiwa_circle.toml") < 1e-3
