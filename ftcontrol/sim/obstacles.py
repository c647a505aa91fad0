"""Static obstacles: a scenario's ``[[obstacles]]`` tables and the geoms they add to the MuJoCo
model (the clearance query of a configuration is :class:`ftcontrol.sim.clearance.Clearance`).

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
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ftcontrol.control.limits.obstacles import OBSTACLE_PREFIX
from ftcontrol.errors import InputError
from ftcontrol.sim.path_specs import Length, Position, Quaternion, Vec3
from ftcontrol.sim.rotations import rpy_to_quat

__all__ = [
    "OBSTACLE_RGBA",
    "BoxObstacle",
    "CapsuleObstacle",
    "ObstacleSpec",
    "SphereObstacle",
    "add_obstacles",
    "obstacle_limit",
    "point_distance",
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


def point_distance(obstacle: SphereObstacle | BoxObstacle | CapsuleObstacle, point: Sequence[float] | FloatArray) -> float:
    """Signed distance (m) from ``point`` (``(3,)``, world frame) to the obstacle's surface
    (negative inside): ``|p - c| - r`` for a sphere, the distance to the segment less ``r``
    for a capsule, the distance to the box (in its frame) for a box."""
    p = np.asarray(point, dtype=np.float64) - np.asarray(obstacle.position, dtype=np.float64)
    if isinstance(obstacle, SphereObstacle):
        return float(np.linalg.norm(p)) - float(obstacle.radius)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, obstacle.orientation())
    local = R.reshape(3, 3).T @ p
    if isinstance(obstacle, CapsuleObstacle):
        h = float(obstacle.half_length)
        return float(np.linalg.norm(local - np.array([0.0, 0.0, np.clip(local[2], -h, h)]))) - float(obstacle.radius)
    q = np.abs(local) - np.asarray(obstacle.size, dtype=np.float64)
    return float(np.linalg.norm(np.maximum(q, 0.0))) + min(float(q.max()), 0.0)
