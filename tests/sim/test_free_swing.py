"""Free-swinging failures: physics invariants (English and Maciejewski 1998)."""

from __future__ import annotations

import math

import numpy as np
from conftest import SCENARIOS

from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation


def _run(name: str, joint: str, delay: float, brake: bool = True, strategy: str = "min-norm", hold: bool = False):
    sc = load_scenario(SCENARIOS / name)
    path = {"type": "hold", "duration": 1.2, "settle": 0.3} if hold else {
        **sc.path.model_dump(exclude_none=True), "duration": 1.2, "settle": 0.3}
    sc = sc.with_overrides(path=path, failures=[{"joint": joint, "time": 0.2, "mode": "free", "detection_delay": delay,
                                                  "brake_on_detection": brake}])
    sim = build_simulation(sc, strategy=strategy)
    rec = sim.run()
    return sim, rec


def test_free_joint_under_gravity_swings_then_the_brake_holds() -> None:
    sim, rec = _run("campaign_iiwa.toml", "j2", 0.3)
    e = rec.failures[0]
    assert e.mode == "free" and math.isfinite(e.failure_angle) and math.isfinite(e.locked_angle)
    assert abs(e.locked_angle - e.failure_angle) > 0.01  # the shoulder dropped under gravity
    k = rec.size
    after = rec.t[:k] >= e.detected_time + 0.01
    assert np.max(np.abs(rec.q[:k][after, e.index] - e.locked_angle)) < 2e-3  # held by the brake


def test_unloaded_horizontal_planar_joint_barely_moves() -> None:
    """The planar 3R holding its pose in the horizontal plane: gravity does not load j3 and
    nothing else moves, so the free joint stays put (on a moving path it is swung by the
    others' accelerations: 0.19 rad in 0.3 s on the campaign line)."""
    sim, rec = _run("campaign_planar3r.toml", "j3", 0.3, hold=True)
    e = rec.failures[0]
    assert abs(e.locked_angle - e.failure_angle) < 0.01


def test_passive_joint_without_brake_stays_unlocked() -> None:
    sim, rec = _run("campaign_iiwa.toml", "j2", 0.1, brake=False)
    e = rec.failures[0]
    assert math.isnan(e.locked_angle) and not sim.controller.working[e.index]
