"""The ``[path]`` table of a scenario: one pydantic model per path type, discriminated on
``type``; the single source of truth for the keys, their ranges and their meaning.

Each model validates its table (unknown keys are refused with the list of the keys that
type allows) and :meth:`~PathSpecBase.build` turns it into the trajectory object of
:mod:`ftcontrol.sim.trajectories`. :func:`make_path` does both for a plain mapping.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from ftcontrol.errors import DimensionError, InputError, ScenarioError
from ftcontrol.sim.rotations import rpy_to_quat
from ftcontrol.sim.trajectories import CirclePath, FigureEightPath, HoldPath, LinePath, Path, WaypointPath, in_plane_basis
from ftcontrol.validation import first_error

__all__ = [
    "ALLOWED_KEYS",
    "PATH_TYPES",
    "WAYPOINT_KEYS",
    "CircleSpec",
    "FigureEightSpec",
    "HoldSpec",
    "LineSpec",
    "PathSpec",
    "PathSpecBase",
    "Waypoint",
    "WaypointsSpec",
    "make_path",
    "validate_path_spec",
]

FloatArray = NDArray[np.float64]

# --------------------------------------------------------------------------------------
# Field types: finite numbers (no bools, no strings), ranges, fixed-length vectors
# --------------------------------------------------------------------------------------


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"must be finite, got {value!r}")
    return x


def _positive(value: Any) -> float:
    x = _number(value)
    if x <= 0.0:
        raise ValueError(f"must be > 0, got {value!r}")
    return x


def _non_negative(value: Any) -> float:
    x = _number(value)
    if x < 0.0:
        raise ValueError(f"must be >= 0, got {value!r}")
    return x


def _items(n: int) -> Any:
    def check(value: Any) -> list[Any]:
        if isinstance(value, np.ndarray):
            items: list[Any] = list(value.reshape(-1)) if value.ndim == 1 else [value]
        elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
            items = list(value)
        else:
            raise ValueError(f"must be a list of {n} numbers, got {value!r}")
        if len(items) != n:
            raise ValueError(f"must be a list of {n} numbers, got {len(items)} items")
        return items

    return check


def _nonzero(value: list[float]) -> list[float]:
    if float(np.linalg.norm(np.asarray(value, dtype=float))) < 1e-9:
        raise ValueError(f"must be nonzero, got {value!r}")
    return value


MAX_DURATION = 86_400.0
"""Longest path (s): one day of simulated time (a run is also refused if it cannot fit in memory)."""
MAX_SETTLE = 3_600.0
"""Longest settle time (s)."""
MAX_LENGTH = 100.0
"""Largest radius / size / distance of a path (m): far beyond any arm's reach."""
MAX_COORD = 1.0e4
"""Largest |coordinate| of a position (m)."""
MAX_DIRECTION = 1.0e6
"""Largest |component| of a direction or quaternion before normalisation."""


def _within(lo: float, hi: float, unit: str, *, lo_open: bool = False) -> Any:
    """An after-validator: ``lo <(=) x <= hi``, else 'must be in (lo, hi] unit, got x'."""
    def check(x: float) -> float:
        if x > hi or x < lo or (lo_open and x == lo):
            raise ValueError(f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}]{unit}, got {x!r}")
        return x

    return AfterValidator(check)


def _components(bound: float) -> Any:
    def check(v: list[float]) -> list[float]:
        for x in v:
            if abs(x) > bound:
                raise ValueError(f"components must be in [-{bound:g}, {bound:g}], got {v!r}")
        return v

    return AfterValidator(check)


Number = Annotated[float, BeforeValidator(_number)]
# constraints before the BeforeValidator: they land in the JSON Schema (exclusiveMinimum,
# minItems, ...) while the messages are the validators' own (they run first)
Positive = Annotated[float, Field(gt=0), BeforeValidator(_positive)]
NonNegative = Annotated[float, Field(ge=0), BeforeValidator(_non_negative)]
Vec3 = Annotated[list[Number], Field(min_length=3, max_length=3), BeforeValidator(_items(3))]
Vec4 = Annotated[list[Number], Field(min_length=4, max_length=4), BeforeValidator(_items(4))]
Direction = Annotated[Vec3, _components(MAX_DIRECTION), AfterValidator(_nonzero)]
Quaternion = Annotated[Vec4, _components(MAX_DIRECTION), AfterValidator(_nonzero)]
Position = Annotated[Vec3, _components(MAX_COORD)]
Duration = Annotated[float, Field(gt=0, le=MAX_DURATION), BeforeValidator(_positive),
                     _within(0.0, MAX_DURATION, " s", lo_open=True)]
Settle = Annotated[float, Field(ge=0, le=MAX_SETTLE), BeforeValidator(_non_negative), _within(0.0, MAX_SETTLE, " s")]
Length = Annotated[float, Field(gt=0, le=MAX_LENGTH), BeforeValidator(_positive),
                   _within(1e-6, MAX_LENGTH, " m")]
Tolerance = Annotated[float, Field(ge=0, le=1.0), BeforeValidator(_non_negative), _within(0.0, 1.0, " m")]
AngleTolerance = Annotated[float, Field(ge=0, le=math.pi), BeforeValidator(_non_negative),
                           _within(0.0, math.pi, " rad")]
Turns = Annotated[float, Field(gt=0, le=1000), BeforeValidator(_positive), _within(0.0, 1000.0, "", lo_open=True)]


def _unit(v: Sequence[float]) -> FloatArray:
    vec = np.array([float(x) for x in v], dtype=float)
    return vec / float(np.linalg.norm(vec))


def _vec(v: Sequence[float]) -> FloatArray:
    return np.array([float(x) for x in v], dtype=float)


def _start_pose(start_position: ArrayLike, start_quat: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p0 = np.asarray(start_position, dtype=float)
    q0 = np.asarray(start_quat, dtype=float)
    if p0.shape != (3,) or not np.all(np.isfinite(p0)):
        raise DimensionError(f"start_position must be 3 finite numbers, got {start_position!r}")
    if q0.shape != (4,) or not np.all(np.isfinite(q0)) or float(np.linalg.norm(q0)) < 1e-9:
        raise DimensionError(f"start_quat must be 4 finite numbers, not all zero, got {start_quat!r}")
    return p0.copy(), q0 / np.linalg.norm(q0)


# --------------------------------------------------------------------------------------
# The models
# --------------------------------------------------------------------------------------


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PathSpecBase(_Spec):
    """The keys every path type has: its length and how the run is judged."""

    type: str = Field(description="path type: hold, line, circle, figure-eight or waypoints")
    duration: Duration = Field(description="length of the path in seconds (> 0)")
    tolerance: Tolerance = Field(
        default=0.005, description="position tolerance in metres deciding `task_completed`"
    )
    orientation_tolerance: AngleTolerance = Field(
        default=0.05, description="orientation tolerance in radians deciding `task_completed` (pose tasks)"
    )
    settle: Settle = Field(default=0.5, description="seconds simulated after the path ends")

    @property
    def resolved_duration(self) -> float:
        """The path's duration in seconds."""
        return float(self.duration)

    def build(self, start_position: ArrayLike, start_quat: ArrayLike) -> Path:
        """The trajectory from the start pose (``(3,)`` position in metres, ``(4,)``
        quaternion ``(w, x, y, z)``, normalised here).

        Raises:
            DimensionError: ``start_position`` / ``start_quat`` of the wrong shape.
        """
        p0, q0 = _start_pose(start_position, start_quat)
        return self._build(p0, q0)

    def _build(self, p0: FloatArray, q0: FloatArray) -> Path:
        raise NotImplementedError


class HoldSpec(PathSpecBase):
    """``type = "hold"``: hold the start pose for ``duration`` seconds."""

    type: Literal["hold"] = Field(description="hold the start pose")

    def _build(self, p0: FloatArray, q0: FloatArray) -> HoldPath:
        return HoldPath(self.duration, p0, q0)


class LineSpec(PathSpecBase):
    """``type = "line"``: a straight line from the start, to ``end`` or by ``offset``
    (exactly one of the two); the orientation is held."""

    type: Literal["line"] = Field(description="straight line from the start position")
    end: Position | None = Field(default=None, description="end position [x, y, z] in metres, world frame")
    offset: Position | None = Field(default=None, description="end position relative to the start [dx, dy, dz] in metres")

    @model_validator(mode="after")
    def _one_end(self) -> LineSpec:
        if self.end is not None and self.offset is not None:
            raise InputError("give exactly one of [path].end (absolute) or [path].offset, not both", field="offset")
        if self.end is None and self.offset is None:
            raise InputError("one of [path].end (absolute) or [path].offset (relative) is required", field="end")
        return self

    def _build(self, p0: FloatArray, q0: FloatArray) -> LinePath:
        end = _vec(self.end) if self.end is not None else p0 + _vec(self.offset or ())
        return LinePath(self.duration, p0, q0, end)


class _PlanarSpec(PathSpecBase):
    normal: Direction = Field(description="normal [x, y, z] of the curve's plane (nonzero; normalised)")
    center: Position | None = Field(
        default=None,
        description="centre [x, y, z] in metres; if given, a start off the curve is blended onto it "
        "over the first 20 % of the duration",
    )
    turns: Turns = Field(default=1.0, description="number of laps (> 0)")


class CircleSpec(_PlanarSpec):
    """``type = "circle"``: counter-clockwise about ``normal``. Without ``center`` the circle
    passes through the start (``center = start - radius u``, ``u`` the projection of world
    x, else y, on the plane); with ``center``, ``u`` points from it toward the start."""

    type: Literal["circle"] = Field(description="circle in the plane normal to `normal`")
    radius: Length = Field(description="radius in metres (> 0)")

    def _build(self, p0: FloatArray, q0: FloatArray) -> CirclePath:
        normal = _unit(self.normal)
        if self.center is None:
            u, _ = in_plane_basis(normal)
            center = p0 - self.radius * u
        else:
            center = _vec(self.center)
            u, _ = in_plane_basis(normal, preferred=p0 - center)
        return CirclePath(
            self.duration, p0, q0, center=center, u=u, normal=normal, radius=self.radius, turns=self.turns
        )


class FigureEightSpec(_PlanarSpec):
    """``type = "figure-eight"``: lemniscate of Gerono, ``size`` wide along ``u`` (the
    projection of world x, else y) and half that along ``v``; without ``center`` it starts
    at its crossing point, the start."""

    type: Literal["figure-eight"] = Field(description="figure eight in the plane normal to `normal`")
    size: Length = Field(description="half-width a in metres (> 0): the curve spans [-a, a] x [-a/2, a/2]")

    def _build(self, p0: FloatArray, q0: FloatArray) -> FigureEightPath:
        normal = _unit(self.normal)
        u, _ = in_plane_basis(normal)
        center = p0 if self.center is None else _vec(self.center)
        return FigureEightPath(self.duration, p0, q0, center=center, u=u, normal=normal, size=self.size, turns=self.turns)


class Waypoint(_Spec):
    """One entry of ``[path].points``; at most one of ``quat`` and ``rpy`` (without either
    the previous orientation is kept)."""

    time: Number = Field(description="seconds from the start; strictly increasing, the first > 0")
    position: Position = Field(description="position [x, y, z] in metres, world frame")
    quat: Quaternion | None = Field(default=None, description="orientation [w, x, y, z] (nonzero; normalised)")
    rpy: Vec3 | None = Field(default=None, description="orientation as roll, pitch, yaw in radians (extrinsic x-y-z)")

    @model_validator(mode="after")
    def _one_orientation(self) -> Waypoint:
        if self.quat is not None and self.rpy is not None:
            raise InputError("give at most one of quat or rpy, not both", field="rpy")
        return self


def _non_empty(value: Any) -> Any:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence) or len(value) == 0:
        raise ValueError("must be a non-empty list of {time, position, quat?/rpy?} tables")
    return value


class WaypointsSpec(PathSpecBase):
    """``type = "waypoints"``: straight segments through timed waypoints from the start pose,
    a quintic time scaling per segment, orientations slerped along the shortest arc."""

    type: Literal["waypoints"] = Field(description="timed waypoints")
    duration: Duration | None = Field(  # type: ignore[assignment]
        default=None,
        description="length of the path in seconds, >= the last waypoint time (required in a scenario "
        "file; make_path defaults it to the last waypoint time); the last pose is held until then",
    )
    points: Annotated[list[Waypoint], BeforeValidator(_non_empty)] = Field(
        description="the waypoints: a non-empty list of {time, position, quat?/rpy?} tables"
    )

    @model_validator(mode="after")
    def _times(self) -> WaypointsSpec:
        last = 0.0
        for i, point in enumerate(self.points):
            if point.time <= last:
                what = "> 0" if i == 0 else f"> the previous waypoint time {last:g}"
                raise InputError(f"must be {what} (strictly increasing), got {point.time!r}", field=f"points[{i}].time")
            last = point.time
        if self.duration is not None and self.duration < last:
            raise InputError(f"must be >= the last waypoint time {last:g}, got {self.duration!r}", field="duration")
        return self

    @property
    def resolved_duration(self) -> float:
        """``duration``, or the last waypoint time when it is not given."""
        return float(self.duration if self.duration is not None else self.points[-1].time)

    def _build(self, p0: FloatArray, q0: FloatArray) -> WaypointPath:
        times, positions, quats = [0.0], [p0], [q0]
        for point in self.points:
            if point.quat is not None:
                q = _unit(point.quat)
            elif point.rpy is not None:
                q = rpy_to_quat(_vec(point.rpy))
            else:
                q = quats[-1]
            times.append(float(point.time))
            positions.append(_vec(point.position))
            quats.append(q)
        return WaypointPath(self.resolved_duration, times, positions, quats)


PathSpec = Annotated[
    HoldSpec | LineSpec | CircleSpec | FigureEightSpec | WaypointsSpec, Field(discriminator="type")
]
"""A ``[path]`` table: one of the path models, chosen by its ``type``."""

SPEC_TYPES: dict[str, type[PathSpecBase]] = {
    "hold": HoldSpec,
    "line": LineSpec,
    "circle": CircleSpec,
    "figure-eight": FigureEightSpec,
    "waypoints": WaypointsSpec,
}
"""The model of each path type."""

PATH_TYPES: tuple[str, ...] = tuple(SPEC_TYPES)
"""The accepted values of ``[path].type``."""

ALLOWED_KEYS: dict[str, set[str]] = {kind: set(model.model_fields) for kind, model in SPEC_TYPES.items()}
"""The keys allowed in ``[path]`` for each path type (``type`` and the common keys included)."""

WAYPOINT_KEYS: set[str] = set(Waypoint.model_fields)
"""The keys allowed in each table of ``[path].points``."""

_ADAPTER: TypeAdapter[Any] = TypeAdapter(PathSpec)


def path_field(loc: Sequence[int | str]) -> str:
    """``[path].points[0].time`` for ``loc = ("points", 0, "time")``."""
    return "[path]" + "".join(f"[{r}]" if isinstance(r, int) else f".{r}" for r in loc)


def validate_path_spec(spec: Any, source: str | None = None) -> PathSpecBase:
    """Validate a ``[path]`` mapping (a model is returned as it is).

    Raises:
        ScenarioError: one line naming the field, e.g. ``scenario.toml: [path].radius: must be > 0, got -1``.
    """
    if isinstance(spec, PathSpecBase):
        return spec
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"must be a table, got {type(spec).__name__}", source=source, field="[path]")
    try:
        return _ADAPTER.validate_python(dict(spec))  # type: ignore[no-any-return]
    except ValidationError as exc:
        loc, msg = first_error(exc, PathSpec)
        raise ScenarioError(msg, source=source, field=path_field(loc)) from None


def make_path(
    spec: Mapping[str, Any] | PathSpecBase,
    *,
    start_position: ArrayLike,
    start_quat: ArrayLike,
    source: str | None = None,
) -> Path:
    """Validate a ``[path]`` table (see the models above for the keys) and build the path
    from the start pose.

    Args:
        spec: the ``[path]`` table (e.g. parsed from TOML) or a validated model.
        start_position: ``(3,)`` start position of the end effector (world frame).
        start_quat: ``(4,)`` start orientation ``(w, x, y, z)`` (normalised here).
        source: name of the file the spec came from, for error messages.

    Raises:
        ScenarioError: invalid spec; the message names the field, e.g.
            ``scenario.toml: [path].radius: must be > 0, got -1``.
        DimensionError: ``start_position`` / ``start_quat`` of the wrong shape.
    """
    p0, q0 = _start_pose(start_position, start_quat)
    return validate_path_spec(spec, source).build(p0, q0)
