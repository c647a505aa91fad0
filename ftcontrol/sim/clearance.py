"""The clearance query: how far a configuration of the arm is from a scenario's obstacles
(MuJoCo's ``mj_geomDistance`` between the geoms the arm's joints move and the
``[[obstacles]]`` geoms, :mod:`ftcontrol.sim.obstacles`), for the planners and the oracle
(:class:`~ftcontrol.planning.oracle.ReachProblem`'s ``clearance``)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.control.limits.obstacles import DEFAULT_MARGIN, ClearancePairs, clearance
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import DimensionError
from ftcontrol.sim.obstacles import obstacle_limit
from ftcontrol.sim.physics import load_arm

__all__ = ["Clearance"]

FloatArray = NDArray[np.float64]


class Clearance:
    """The clearance query: how far a configuration of the arm is from the obstacles.

    ``clearance(q)`` is the smallest signed distance (m) between a geom the arm's joints move
    and an obstacle geom (MuJoCo's ``mj_geomDistance``; negative: they overlap), or ``cap``
    when every obstacle is farther than ``cap`` (and always ``cap`` without obstacles).
    ``clearance.free(q)`` says whether that distance is at least :attr:`margin`.

    Args:
        kinematics: the arm, on a model that holds the obstacles (the simulation's
            :func:`~ftcontrol.sim.physics.load_arm` model); :meth:`for_scenario` builds it.
        margin: the safety margin (m) :meth:`free` asks for (the scenario's obstacle limit's).
        cap: distances beyond this (m) are not resolved.

    Not thread-safe (one ``MjData`` per query object).
    """

    def __init__(self, kinematics: ArmKinematics, margin: float = DEFAULT_MARGIN, cap: float = 1.0) -> None:
        self.kinematics = kinematics
        self.margin = float(margin)
        self.cap = float(cap)
        self.pairs = ClearancePairs.for_arm(kinematics)
        self._data = mujoco.MjData(kinematics.model)
        model = kinematics.model
        self._data.qpos[:] = model.key_qpos[0] if model.nkey else model.qpos0

    @classmethod
    def for_scenario(cls, sc: Any, cap: float = 1.0) -> Clearance:
        """The query for a :class:`~ftcontrol.sim.scenario.Scenario`: its arm with its
        obstacles, the margin of its obstacle limit."""
        _, kin, _ = load_arm(sc)  # type: ignore[arg-type]
        decl = obstacle_limit(sc)
        return cls(kin, float(decl.get("margin", DEFAULT_MARGIN)) if decl else DEFAULT_MARGIN, cap)

    @property
    def has_obstacles(self) -> bool:
        """Whether the model holds any obstacle the arm can reach."""
        return bool(self.pairs.arm.size)

    def __call__(self, q: ArrayLike) -> float:
        """The clearance (m) of the arm's joint angles ``q`` (``(n,)``, rad)."""
        qa = np.asarray(q, dtype=np.float64)
        kin = self.kinematics
        if qa.shape != (kin.n,):
            raise DimensionError(f"q must have {kin.n} angles (one per joint: {', '.join(kin.joint_names)}), got shape {qa.shape}")
        if not self.pairs.arm.size:
            return self.cap
        self._data.qpos[kin.qpos_ids] = qa
        mujoco.mj_kinematics(kin.model, self._data)
        return clearance(kin.model, self._data, self.pairs, self.cap)

    def many(self, qs: ArrayLike) -> FloatArray:
        """The clearance (m) of each row of ``qs`` (``(k, n)``)."""
        arr = np.asarray(qs, dtype=np.float64)
        if arr.ndim != 2:
            raise DimensionError(f"qs must be a (k, {self.kinematics.n}) array, got shape {arr.shape}")
        return np.asarray([self(q) for q in arr], dtype=np.float64)

    def free(self, q: ArrayLike) -> bool:
        """Whether ``q`` keeps at least :attr:`margin` from every obstacle."""
        return self(q) >= self.margin
