"""Static obstacles: a scenario's ``[[obstacles]]`` tables, the geoms they add to the MuJoCo
model, and the clearance query of a configuration (for the planners and the oracle).

::

    [[obstacles]]
    type = "sphere"             # sphere | box | capsule
    position = [0.5, 0.2, 0.0]  # m, centre in the world frame
    radius = 0.1                # m (sphere, capsule)

    [[obstacles]]
    type = "box"
    position = [0.0, 1.2, 0.0]
    size = [0.2, 0.1, 0.1]      # m, half-sizes along the box's x, y, z
    rpy = [0, 0, 0.3]           # rad, roll, pitch, yaw (extrinsic x-y-z); or quat = [w, x, y, z]

    [[obstacles]]
    type = "capsule"
    position = [1.0, -1.0, 0.0]
    radius = 0.05
    half_length = 0.3           # m, half the length of the axis (the capsule's local z)
    quat = [1, 0, 0, 0]

Each obstacle becomes a geom ``ftcontrol_obstacle_<k>`` (k = 1, 2, ... in file order) of
the world body, so it moves with nothing; it collides in physics with the arm geoms whose
contype/conaffinity allow it (the planar arms' geoms collide with nothing: there the
controller's :class:`~ftcontrol.control.limits.obstacles.ObstacleLimit`, added to every
scenario with obstacles, alone keeps the arm clear).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ftcontrol.control.limits.obstacles import DEFAULT_MARGIN, OBSTACLE_PREFIX, ClearancePairs, clearance
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import DimensionError, InputError
from ftcontrol.sim.path_specs import Length, Position, Quaternion, Vec3
from ftcontrol.sim.rotations import rpy_to_quat

__all__ = [
    "OBSTACLE_RGBA",
    "BoxObstacle",
    "CapsuleObstacle",
    "Clearance",
    "ObstacleSpec",
    "SphereObstacle",
    "add_obstacles",
    "obstacle_limit",
]

FloatArray = NDArray[np.float64]

OBSTACLE_RGBA = (0.75, 0.2, 0.2, 0.6)
"""Colour of the obstacle geoms (translucent red)."""


class _Obstacle(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    type: str = Field(description="obstacle shape: sphere, box or capsule")
    position: Position = Field(description="m, the centre in the world frame")


class _Oriented(_Obstacle):
    quat: Quaternion | None = Field(default=None, description="orientation as a quaternion [w, x, y, z] (normalised)")
    rpy: Vec3 | None = Field(default=None, description="orientation as roll, pitch, yaw in radians (extrinsic x-y-z)")

    @model_validator(mode="after")
    def _one_orientation(self) -> _Oriented:
        if self.quat is not None and self.rpy is not None:
            raise InputError("give at most one of quat or rpy, not both", field="rpy")
        return self

    def orientation(self) -> FloatArray:
        """The unit quaternion ``(w, x, y, z)`` (identity when neither key is given)."""
        if self.rpy is not None:
            return rpy_to_quat(np.asarray(self.rpy, dtype=float))
        if self.quat is not None:
            q = np.asarray(self.quat, dtype=float)
            return q / float(np.linalg.norm(q))
        return np.array([1.0, 0.0, 0.0, 0.0])


class SphereObstacle(_Obstacle):
    """``type = "sphere"``: a ball of ``radius`` metres."""

    type: Literal["sphere"] = Field(description="a ball")
    radius: Length = Field(description="m")

    def geom_size(self) -> list[float]:
        """MuJoCo's ``size`` of the geom."""
        return [float(self.radius), 0.0, 0.0]


class BoxObstacle(_Oriented):
    """``type = "box"``: a box of half-sizes ``size`` (m), oriented by ``quat`` or ``rpy``."""

    type: Literal["box"] = Field(description="a box")
    size: Annotated[list[Length], Field(min_length=3, max_length=3)] = Field(description="m, half-sizes along x, y, z")

    def geom_size(self) -> list[float]:
        """MuJoCo's ``size`` of the geom."""
        return [float(s) for s in self.size]


class CapsuleObstacle(_Oriented):
    """``type = "capsule"``: the points within ``radius`` of a segment of length
    ``2 half_length`` along the capsule's local z axis."""

    type: Literal["capsule"] = Field(description="a capsule")
    radius: Length = Field(description="m")
    half_length: Length = Field(description="m, half the length of the capsule's axis (its local z)")

    def geom_size(self) -> list[float]:
        """MuJoCo's ``size`` of the geom."""
        return [float(self.radius), float(self.half_length), 0.0]


ObstacleSpec = Annotated[SphereObstacle | BoxObstacle | CapsuleObstacle, Field(discriminator="type")]
"""One ``[[obstacles]]`` table, by ``type``."""

_GEOM_TYPES = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}


def add_obstacles(spec: mujoco.MjSpec, obstacles: Sequence[SphereObstacle | BoxObstacle | CapsuleObstacle]) -> list[str]:
    """Add the obstacles to ``spec``'s world body as static geoms ``ftcontrol_obstacle_<k>``
    (contype = conaffinity = 1); returns their names."""
    names = []
    for k, ob in enumerate(obstacles, start=1):
        name = f"{OBSTACLE_PREFIX}{k}"
        quat = ob.orientation() if isinstance(ob, _Oriented) else np.array([1.0, 0.0, 0.0, 0.0])
        spec.worldbody.add_geom(
            name=name, type=_GEOM_TYPES[ob.type], size=ob.geom_size(), pos=[float(x) for x in ob.position],
            quat=[float(x) for x in quat], rgba=list(OBSTACLE_RGBA), contype=1, conaffinity=1,
        )
        names.append(name)
    return names


def obstacle_limit(sc: Any) -> dict[str, Any] | None:
    """The declaration of a scenario's obstacle limit: its ``[[limits]]`` entry of type
    ``obstacles`` when it has one (margin, influence, approach speed set there), else
    ``{"type": "obstacles"}`` (the defaults) when it has ``[[obstacles]]``, else None."""
    for lim in sc.limits:
        if lim.type == "obstacles":
            return dict(lim.declaration())
    return {"type": "obstacles"} if sc.obstacles else None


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
        from ftcontrol.sim.physics import load_arm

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
