"""The reachability oracle respects obstacles: a continuation that would bring the reduced
arm nearer an obstacle than the margin is not a witness (reason ``obstacle``)."""

from __future__ import annotations

import mujoco
import numpy as np
from conftest import PLANAR3R

from ftcontrol.planning.oracle import build_reach_problem, lock_survives
from ftcontrol.sim.clearance import Clearance
from ftcontrol.sim.scenario import scenario_from_dict
from ftcontrol.sim.simulation import build_simulation


def _scenario(obstacles: list[dict]) -> object:
    return scenario_from_dict({
        "model": {"path": str(PLANAR3R), "task": "planar-xy"},
        "path": {"type": "line", "duration": 3.0, "offset": [-0.3, 0.3, 0.0]},
        "controller": {"strategy": "min-norm"}, "initial": {"q": [0.0, 1.5, -1.0]}, "obstacles": obstacles,
    })


def test_a_lock_whose_continuation_meets_an_obstacle_is_not_survivable() -> None:
    sim = build_simulation(_scenario([]))
    free = build_reach_problem(sim.kinematics, sim.path, samples=24)
    q0 = np.array([0.0, 1.5, -1.0])
    clear = lock_survives(free, q0, 0, 0)  # j1 locked at the start: the other two follow the line
    assert clear.survives
    # a ball 12 cm ahead of the end effector's last position along the line: reached at the end only
    kin = sim.kinematics
    d = mujoco.MjData(kin.model)
    d.qpos[kin.qpos_ids] = clear.path[-1]
    mujoco.mj_kinematics(kin.model, d)
    ahead = d.site_xpos[kin.site_id] + 0.12 * np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)
    sc = _scenario([{"type": "sphere", "position": [float(ahead[0]), float(ahead[1]), 0.0], "radius": 0.07}])
    query = Clearance.for_scenario(sc)
    assert query(q0) > 0.05 and query(clear.path[-1]) < 0.02  # clear at the start, not at the end
    sim2 = build_simulation(sc)
    blocked = build_reach_problem(sim2.kinematics, sim2.path, samples=24, clearance=query, clearance_margin=query.margin)
    verdict = lock_survives(blocked, q0, 0, 0)
    assert not verdict.survives and verdict.reason == "obstacle"
    assert all(query(q) >= query.margin for q in verdict.path)  # every sample it reached was clear
