"""Add a limit to a run, and a limit type of your own, and see them hold.

Run: ``python examples/custom_limit.py [OUT_DIR]``. The planar 3R holding its end effector
spends its redundancy on self-motion at up to ~0.5 rad/s. First a shipped limit type,
declared as a scenario's ``[[limits]]`` table would be (``type = "joint-velocity"``,
``max = 0.05`` rad/s), given to :func:`ftcontrol.run_scenario`: every commanded speed stays
within 0.05 rad/s, and so does every joint's speed in the physics (``summary.json``'s
``max_joint_speed``, to within 1e-4 relative: the joint damping the servo does not
compensate). Then a limit type of our own, registered with
:func:`ftcontrol.control.limits.register_limit`: ``min-sum`` keeps ``q_2 + q_3 >= 0.3`` rad with
one row ``G qdot <= h`` (mink's velocity-damper form, ``-(qdot_2 + qdot_3) <= gain
(q_2 + q_3 - 0.3) / dt``). Relative-maximin alone drives ``q_2 + q_3`` to 0 (the optimum
``min r_i = 1/sqrt(3)``); with the limit it stops at 0.3 and settles for a lower ``min r_i``.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import ftcontrol
from ftcontrol.control.limits import LimitConstraint, LimitContext, WorkingJoints, register_limit
from ftcontrol.resources import shipped_scenario


class MinSum:
    """``sum_{i in joints} q_i >= low`` (rad), as one row over the working joints' velocities."""

    def __init__(self, joints: list[int], low: float, qpos_ids: np.ndarray, gain: float = 0.5) -> None:
        self.joints, self.low, self.gain, self.qpos_ids = joints, low, gain, qpos_ids
        self.index = np.arange(len(qpos_ids))

    def set_working(self, working: WorkingJoints) -> None:
        self.index = working.index

    def compute_constraint(self, data: mujoco.MjData, dt: float) -> LimitConstraint:
        q = data.qpos[self.qpos_ids]
        G = -np.isin(self.index, self.joints).astype(float)[None, :]
        h = np.array([self.gain * (float(q[self.joints].sum()) - self.low) / dt])
        return LimitConstraint(G=G, h=h)


def min_sum(keys: Mapping[str, Any], ctx: LimitContext) -> MinSum:
    """The factory: ``{"type": "min-sum", "joints": ["j2", "j3"], "min": 0.3}``."""
    names = ctx.kinematics.joint_names
    return MinSum([names.index(j) for j in keys["joints"]], float(keys["min"]), ctx.kinematics.qpos_ids, ctx.limit_gain)


register_limit("min-sum", min_sum)


def main(out: Path) -> None:
    scenario = ftcontrol.load_scenario(shipped_scenario("planar3r_hold"))
    free = ftcontrol.run_scenario(scenario, log=False)
    capped = ftcontrol.run_scenario(scenario, out_dir=out / "capped", log=False,
                                    limits=[{"type": "joint-velocity", "max": 0.05}])
    summary = json.loads((out / "capped" / "summary.json").read_text())
    print("free run: max commanded speed", f"{np.abs(free.record.qdot_cmd).max():.3f} rad/s")
    print("capped run: max commanded speed", f"{np.abs(capped.record.qdot_cmd).max():.3f} rad/s,",
          "max_joint_speed (physics)", [round(x, 3) for x in summary["max_joint_speed"]])
    print("joint-velocity cap holds on every command:", bool(np.abs(capped.record.qdot_cmd).max() <= 0.05 + 1e-9))
    print("joint-velocity cap holds in the physics:", max(summary["max_joint_speed"]) <= 0.05 * (1 + 1e-4))
    kept = ftcontrol.run_scenario(scenario, log=False, limits=[{"type": "min-sum", "joints": ["j2", "j3"], "min": 0.3}])
    q_free, q_kept = free.record.q, kept.record.q
    print(f"free run: final q2 + q3 = {q_free[-1, 1] + q_free[-1, 2]:.3f} rad, final min r {free.record.min_r[-1]:.3f}")
    print(f"min-sum run: final q2 + q3 = {q_kept[-1, 1] + q_kept[-1, 2]:.3f} rad, final min r {kept.record.min_r[-1]:.3f}")
    print("min-sum holds q2 + q3 >= 0.3:", bool((q_kept[:, 1] + q_kept[:, 2]).min() >= 0.3 - 1e-3))

if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ftcontrol-limit-")))
