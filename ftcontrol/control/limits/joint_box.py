"""Joint position and velocity limits as one box on ``qdot``, in the form of mink's
``ConfigurationLimit`` and ``VelocityLimit``:

    lb_i = clip(gain (q_min,i - q_i) / dt, -vmax_i, vmax_i)
    ub_i = clip(gain (q_max,i - q_i) / dt, -vmax_i, vmax_i)

(rad/s). Clipping, rather than intersecting, keeps the box non-empty outside the range:
there both bounds point back inside. Unlimited joints get the speed limit alone.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.limits.base import LimitConstraint, WorkingJoints
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import InputError

__all__ = ["JointBoxLimit"]

FloatArray = NDArray[np.float64]

_UNLIMITED = 1e9  # rad: stands for an infinite range; (lo - q) gain is clipped to vmax anyway


class JointBoxLimit:
    """Position limits (the model's joint ranges) and speed limits of the arm's joints.

    Args:
        kinematics: the arm.
        velocity_limits: ``(n,)`` speed limits ``vmax_i > 0`` (rad/s).
        gain: position-limit gain in (0, 1] (mink's ConfigurationLimit gain).
    """

    def __init__(self, kinematics: ArmKinematics, velocity_limits: FloatArray, gain: float) -> None:
        v = np.asarray(velocity_limits, dtype=np.float64).reshape(-1)
        if v.shape != (kinematics.n,) or np.any(~(v > 0)):
            raise InputError(f"need {kinematics.n} positive velocity limits, got {v.tolist()}", field="velocity_limits")
        if not 0 < gain <= 1:
            raise InputError(f"must be in (0, 1], got {gain!r}", field="limit_gain")
        self.kinematics = kinematics
        self.velocity_limits = v
        self.gain = float(gain)
        self.set_working(WorkingJoints(np.arange(kinematics.n), kinematics.qpos_ids, kinematics.dof_ids))

    def set_working(self, working: WorkingJoints) -> None:
        """Cache the ranges and speed limits of the working joints."""
        rng = self.kinematics.range[working.index]
        self._lo = np.where(np.isfinite(rng[:, 0]), rng[:, 0], -_UNLIMITED)
        self._hi = np.where(np.isfinite(rng[:, 1]), rng[:, 1], _UNLIMITED)
        self._vmax = self.velocity_limits[working.index]
        self._qpos = working.qpos_ids

    def compute_constraint(self, data: mujoco.MjData, dt: float) -> LimitConstraint:
        """The box at the joint positions in ``data``."""
        q = data.qpos[self._qpos]
        vmax = self._vmax
        g = self.gain / dt
        lb = self._lo - q
        lb *= g
        np.clip(lb, -vmax, vmax, out=lb)
        ub = self._hi - q
        ub *= g
        np.clip(ub, -vmax, vmax, out=ub)
        return LimitConstraint(lb, ub)
