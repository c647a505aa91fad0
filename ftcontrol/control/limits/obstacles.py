"""Obstacle avoidance: a velocity damper (Faverjon and Tournassoud 1987) between the arm's
geoms and static obstacle geoms, giving rows ``G qdot <= h``, and the clearance query the
planners use.

For each pair (arm geom ``a``, obstacle geom ``o``) MuJoCo's ``mj_geomDistance`` gives the
signed distance ``d`` (m; negative when they overlap) and the nearest points ``p_a``,
``p_o``. With ``n = (p_o - p_a)/|p_o - p_a|`` (from the arm towards the obstacle) and the
obstacle static, the distance changes as ``d_dot = -n^T J_a(p_a) qdot`` (``J_a`` the
``(3, n_w)`` translational Jacobian of the arm body's material point at ``p_a``). Every pair
with ``d < d_i`` gives the row::

    d_dot >= -xi (d - d_s) / (d_i - d_s)
    <=>  n^T J_a qdot <= xi (d - d_s) / (d_i - d_s)        (G row = -grad_q d,  h)

with ``d_s`` the safety margin (m), ``d_i > d_s`` the influence distance (m) and ``xi``
(m/s) the approach speed allowed at ``d = d_i``. In continuous time ``d - d_s`` can only
decay exponentially (rate ``xi/(d_i - d_s)``), so ``d`` never crosses ``d_s``; inside the
margin the row asks the arm to move away (``h < 0``). With a control period ``dt`` the
decay per step is ``1 - dt xi/(d_i - d_s)``, which the constructor keeps in ``(0, 1)``.

mink's ``CollisionAvoidanceLimit`` is not used: it drops the pairs that fail MuJoCo's
contype/conaffinity test (the planar arms' geoms collide with nothing) and those of a
body and its parent (the first link against an obstacle in the world body), both of which
an obstacle limit must keep.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np
from mink.utils import get_body_geom_ids, get_subtree_body_ids
from numpy.typing import NDArray

from ftcontrol.control.limits.base import LimitConstraint, WorkingJoints
from ftcontrol.core.kinematics import ArmKinematics

__all__ = [
    "OBSTACLE_PREFIX",
    "DEFAULT_MARGIN",
    "DEFAULT_INFLUENCE",
    "DEFAULT_APPROACH_SPEED",
    "ClearancePairs",
    "ObstacleLimit",
    "clearance",
    "moving_geoms",
    "obstacle_geoms",
]

OBSTACLE_PREFIX = "ftcontrol_obstacle_"
"""Name prefix of the geoms added for a scenario's ``[[obstacles]]`` (``ftcontrol_obstacle_1``...)."""

DEFAULT_MARGIN = 0.02
"""m: default safety margin ``d_s``."""
DEFAULT_INFLUENCE = 0.10
"""m: default influence distance ``d_i - d_s`` beyond the margin."""
DEFAULT_APPROACH_SPEED = 0.5
"""m/s: default approach speed ``xi`` allowed at the influence distance."""

_NO_ROWS = LimitConstraint()
FloatArray = NDArray[np.float64]


def obstacle_geoms(model: mujoco.MjModel) -> list[int]:
    """Ids of the geoms named ``ftcontrol_obstacle_*`` (a scenario's obstacles), in id order."""
    out = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        if name is not None and name.startswith(OBSTACLE_PREFIX):
            out.append(g)
    return out


def moving_geoms(kinematics: ArmKinematics) -> list[int]:
    """The geoms the arm's joints move (the subtrees of the bodies carrying them, mink's
    helpers), in id order: the collision geoms (``contype`` or ``conaffinity`` nonzero) when
    there are any, else all of them (an arm whose geoms collide with nothing, as the planar
    arms, is still kept clear by its visible geoms)."""
    model = kinematics.model
    bodies: set[int] = set()
    for j in kinematics.joint_ids:
        bodies.update(get_subtree_body_ids(model, int(model.jnt_bodyid[j])))
    geoms = sorted(g for b in bodies for g in get_body_geom_ids(model, b))
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    return colliding or geoms


class ClearancePairs(NamedTuple):
    """The (arm geom, obstacle geom) pairs of a model, with their bounding-sphere radii.

    Attributes:
        arm: ``(p,)`` arm geom ids.
        obstacle: ``(p,)`` obstacle geom ids.
        rsum: ``(p,)`` sum of the two geoms' bounding-sphere radii (m), for a cheap pre-test.
    """

    arm: NDArray[np.int64]
    obstacle: NDArray[np.int64]
    rsum: FloatArray

    @classmethod
    def for_arm(cls, kinematics: ArmKinematics, obstacles: Sequence[int] | None = None) -> ClearancePairs:
        """Every arm geom (:func:`moving_geoms`) against every obstacle (default:
        :func:`obstacle_geoms`)."""
        model = kinematics.model
        obs = obstacle_geoms(model) if obstacles is None else [int(o) for o in obstacles]
        arm = moving_geoms(kinematics)
        a = np.asarray([g for g in arm for _ in obs], dtype=np.int64)
        o = np.asarray([g for _ in arm for g in obs], dtype=np.int64)
        return cls(a, o, np.asarray(model.geom_rbound[a] + model.geom_rbound[o], dtype=np.float64))

    def near(self, data: mujoco.MjData, distance: float) -> NDArray[np.int64]:
        """Indices of the pairs whose bounding spheres are within ``distance`` (m)."""
        diff = data.geom_xpos[self.arm] - data.geom_xpos[self.obstacle]
        gap = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - self.rsum
        return np.flatnonzero(gap < distance)


def clearance(model: mujoco.MjModel, data: mujoco.MjData, pairs: ClearancePairs, cap: float = 1.0) -> float:
    """The smallest signed distance (m) between an arm geom and an obstacle at the geom
    poses in ``data`` (``mj_kinematics`` done), MuJoCo's ``mj_geomDistance``; ``cap`` when
    every pair is farther than ``cap`` (or there is no pair). Negative: they overlap."""
    best = float(cap)
    for k in pairs.near(data, cap):
        d = mujoco.mj_geomDistance(model, data, int(pairs.arm[k]), int(pairs.obstacle[k]), best, None)
        best = min(best, float(d))
    return best


class ObstacleLimit:
    """Keep the arm's geoms ``margin`` metres from the obstacles (the velocity damper of the
    module docstring).

    Args:
        kinematics: the arm (its model holds the obstacle geoms).
        margin: ``d_s`` (m, >= 0).
        influence: ``d_i - d_s`` (m, > 0): pairs nearer than ``margin + influence`` give rows.
        approach_speed: ``xi`` (m/s, > 0).
        obstacles: obstacle geom ids (default: :func:`obstacle_geoms`).

    Raises:
        ValueError: a non-positive influence or approach speed, a negative margin.
    """

    def __init__(self, kinematics: ArmKinematics, margin: float = DEFAULT_MARGIN, influence: float = DEFAULT_INFLUENCE,
                 approach_speed: float = DEFAULT_APPROACH_SPEED, obstacles: Sequence[int] | None = None) -> None:
        if not margin >= 0:
            raise ValueError(f"the obstacle margin must be >= 0 m, got {margin!r}")
        if not influence > 0:
            raise ValueError(f"the obstacle influence distance must be > 0 m, got {influence!r}")
        if not approach_speed > 0:
            raise ValueError(f"the obstacle approach speed must be > 0 m/s, got {approach_speed!r}")
        self.kinematics = kinematics
        self.margin = float(margin)
        self.influence = float(influence)
        self.approach_speed = float(approach_speed)
        self.pairs = ClearancePairs.for_arm(kinematics, obstacles)
        model = kinematics.model
        self._fromto = np.empty(6)
        self._jac = np.empty((3, model.nv))
        self._dofs = kinematics.dof_ids

    def set_working(self, working: WorkingJoints) -> None:
        """Keep the columns of the working joints."""
        self._dofs = working.dof_ids

    def rows(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(G, h, d)``: the rows over all the arm's dofs (``(k, nv)``) of the pairs within the
        influence distance, and their distances ``(k,)`` (m); the rate gain is in ``h`` per
        second (no ``dt``: the damper is a continuous-time bound on ``d_dot``)."""
        model = self.kinematics.model
        reach = self.margin + self.influence
        idx = self.pairs.near(data, reach)
        G = np.zeros((idx.size, model.nv))
        h = np.empty(idx.size)
        d = np.empty(idx.size)
        k = 0
        for i in idx:
            a, o = int(self.pairs.arm[i]), int(self.pairs.obstacle[i])
            dist = float(mujoco.mj_geomDistance(model, data, a, o, reach, self._fromto))
            if dist >= reach:
                continue
            n = self._fromto[3:] - self._fromto[:3]
            norm = float(np.linalg.norm(n))
            if norm < 1e-12:  # touching: no direction; skip (the neighbours' rows hold)
                continue
            n /= norm
            if dist < 0:  # overlapping: MuJoCo's points are swapped, so is the direction
                n = -n
            mujoco.mj_jac(model, data, self._jac, None, self._fromto[:3], int(model.geom_bodyid[a]))
            G[k] = n @ self._jac
            h[k] = self.approach_speed * (dist - self.margin) / self.influence
            d[k] = dist
            k += 1
        return G[:k], h[:k], d[:k]

    def compute_constraint(self, data: mujoco.MjData, dt: float) -> LimitConstraint:
        """The rows at ``data`` for the working joints (none when every obstacle is beyond the
        influence distance)."""
        G, h, _ = self.rows(data)
        if not h.size:
            return _NO_ROWS
        return LimitConstraint(G=G[:, self._dofs], h=h)
