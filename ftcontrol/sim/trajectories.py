"""End-effector target paths: pose, linear velocity and angular velocity as functions of time.

Conventions: positions in metres in the world frame, quaternions in MuJoCo order
``(w, x, y, z)``, angular velocities in rad/s in the world frame, times in seconds.

Time scaling
------------
Every path is driven by the quintic ("minimum-jerk") time scaling

.. math::

    \\tau = t / T, \\qquad s(\\tau) = 10\\tau^3 - 15\\tau^4 + 6\\tau^5, \\qquad
    \\frac{ds}{d\\tau} = 30\\tau^2 (1 - \\tau)^2,

so ``s(0) = 0``, ``s(1) = 1`` and the first and second derivatives vanish at both ends:
the target starts at rest and stops at rest. Velocities are exact analytic derivatives
(chain rule ``dp/dt = dp/ds * ds/dtau / T``), never finite differences. Times are clamped
to ``[0, T]``: before 0 the target is the start, after ``T`` it is the end pose with zero
velocity.

Path types (``[path]`` table of a scenario, see :func:`make_path`)
------------------------------------------------------------------
* ``hold``: the start pose for ``duration`` seconds.
* ``line``: ``p(t) = p0 + s(t) (p_end - p0)``.
* ``circle``: ``p(theta) = c + r (cos(theta) u + sin(theta) v)``, ``theta = 2 pi turns s(t)``.
* ``figure-eight``: lemniscate of Gerono
  ``p(theta) = c + a (sin(theta) u + sin(theta) cos(theta) v)``.
* ``waypoints``: straight segments with a quintic scaling per segment, orientations
  slerped along the shortest arc with the same scaling.

Except for ``waypoints`` the orientation is held at the start orientation (angular
velocity 0).
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.errors import DimensionError, ScenarioError

__all__ = [
    "ALLOWED_KEYS",
    "BLEND_FRACTION",
    "PATH_TYPES",
    "CirclePath",
    "FigureEightPath",
    "HoldPath",
    "LinePath",
    "Path",
    "PathSample",
    "WaypointPath",
    "in_plane_basis",
    "make_path",
    "quat_exp",
    "quat_log",
    "quat_mul",
    "quintic",
    "rpy_to_quat",
]

FloatArray = NDArray[np.float64]

PATH_TYPES: tuple[str, ...] = ("hold", "line", "circle", "figure-eight", "waypoints")
"""The accepted values of ``[path].type``."""

ALLOWED_KEYS: dict[str, set[str]] = {
    "hold": {"type", "duration"},
    "line": {"type", "duration", "end", "offset"},
    "circle": {"type", "duration", "radius", "normal", "center", "turns"},
    "figure-eight": {"type", "duration", "size", "normal", "center", "turns"},
    "waypoints": {"type", "duration", "points"},
}
"""The keys allowed in ``[path]`` for each path type (``type`` included)."""

WAYPOINT_KEYS: set[str] = {"time", "position", "quat", "rpy"}
"""The keys allowed in each table of ``[path].points``."""

BLEND_FRACTION: float = 0.2
"""Fraction of the duration over which a start off the curve is blended onto it."""

_DEGENERATE = 1e-3  # below this norm a projected axis is considered degenerate


# --------------------------------------------------------------------------------------
# Sample type and time scaling
# --------------------------------------------------------------------------------------


class PathSample(NamedTuple):
    """The target at one instant.

    Attributes:
        position: ``(3,)`` position in metres, world frame.
        quat: ``(4,)`` unit quaternion ``(w, x, y, z)`` (sign not normalised: ``w`` may
            be negative; consecutive samples are sign-continuous).
        velocity: ``(3,)`` linear velocity ``dp/dt`` in m/s (exact analytic derivative).
        angular_velocity: ``(3,)`` angular velocity ``omega`` in rad/s, world frame, i.e.
            ``dq/dt = 1/2 [0, omega] * q``.
    """

    position: FloatArray
    quat: FloatArray
    velocity: FloatArray
    angular_velocity: FloatArray


def quintic(tau: float) -> tuple[float, float]:
    """Quintic time scaling and its derivative.

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` and ``ds/dtau = 30 tau^2 (1 - tau)^2``,
    with ``tau`` clamped to ``[0, 1]`` (so ``s`` is 0 before and 1 after, with zero slope).

    Args:
        tau: normalised time.

    Returns:
        ``(s, ds/dtau)``.
    """
    if tau <= 0.0:
        return 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    ds = 30.0 * tau * tau * (1.0 - tau) ** 2
    return s, ds


# --------------------------------------------------------------------------------------
# Quaternion helpers (MuJoCo order w, x, y, z)
# --------------------------------------------------------------------------------------


def quat_mul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of quaternions ``(w, x, y, z)`` (rotation ``b`` then ``a``)."""
    aw, ax, ay, az = np.asarray(a, dtype=float)
    bw, bx, by, bz = np.asarray(b, dtype=float)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _quat_conj(q: FloatArray) -> FloatArray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_exp(rotvec: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation vector ``r = angle * axis``.

    ``exp(r) = (cos(|r|/2), sin(|r|/2) r / |r|)``, evaluated without division by zero
    (``sin(|r|/2)/|r| = sinc(|r| / 2 pi) / 2`` with numpy's normalised ``sinc``).
    """
    r = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(r))
    return np.concatenate(([math.cos(0.5 * angle)], 0.5 * np.sinc(angle / (2.0 * math.pi)) * r))


def quat_log(q: ArrayLike) -> FloatArray:
    """Rotation vector ``angle * axis`` of a unit quaternion (inverse of :func:`quat_exp`).

    ``angle = 2 atan2(|q_xyz|, q_w)``; the result is the shortest rotation only when
    ``q_w >= 0`` (the caller chooses the sign).
    """
    qa = np.asarray(q, dtype=float)
    xyz = qa[1:]
    n = float(np.linalg.norm(xyz))
    if n < 1e-12:
        return 2.0 * xyz / qa[0] if qa[0] != 0.0 else np.zeros(3)
    angle = 2.0 * math.atan2(n, float(qa[0]))
    return angle * xyz / n


def rpy_to_quat(rpy: ArrayLike) -> FloatArray:
    """Quaternion of roll-pitch-yaw angles, extrinsic x-y-z (fixed axes).

    ``R = Rz(yaw) Ry(pitch) Rx(roll)``, i.e. ``q = qz(yaw) * qy(pitch) * qx(roll)``.
    """
    roll, pitch, yaw = (float(a) for a in np.asarray(rpy, dtype=float))
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    qy = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return quat_mul(qz, quat_mul(qy, qx))


def in_plane_basis(normal: ArrayLike, preferred: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Orthonormal basis ``(u, v)`` of the plane with unit normal ``n``, ``v = n x u``.

    ``u`` is the normalised projection ``w - (w . n) n`` of ``preferred`` if given and not
    degenerate, else of the world x axis, else (x nearly parallel to ``n``) of the world
    y axis. "Degenerate" means a projection of norm below 1e-3 (relative to ``|w|``).

    Args:
        normal: unit normal of the plane.
        preferred: optional direction to project for ``u``.

    Returns:
        ``(u, v)``, so ``(u, v, n)`` is a right-handed orthonormal frame.
    """
    n = np.asarray(normal, dtype=float)
    candidates = [] if preferred is None else [np.asarray(preferred, dtype=float)]
    candidates += [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])]
    for w in candidates:
        wn = float(np.linalg.norm(w))
        if wn == 0.0:
            continue
        proj = w - float(w @ n) * n
        pn = float(np.linalg.norm(proj))
        if pn > _DEGENERATE * wn:
            u = proj / pn
            return u, np.cross(n, u)
    raise AssertionError("unreachable: x and y cannot both be parallel to a unit normal")


# --------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------


class Path(ABC):
    """A time-parametrised end-effector target.

    Attributes:
        duration: length ``T`` of the path in seconds (``> 0``).
        kind: the path type, one of :data:`PATH_TYPES`.
    """

    kind: str = ""
    duration: float

    def __init__(self, duration: float) -> None:
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be finite and > 0, got {duration}")
        self.duration = float(duration)

    def _clamp(self, t: float) -> float:
        t = float(t)
        if math.isnan(t):
            raise ValueError("t must not be NaN")
        return min(max(t, 0.0), self.duration)

    @abstractmethod
    def sample(self, t: float) -> PathSample:
        """The target at time ``t`` (clamped to ``[0, duration]``)."""

    def positions(self, n: int = 200) -> FloatArray:
        """``(n, 3)`` target positions at ``n`` evenly spaced times over ``[0, duration]``."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        times = np.linspace(0.0, self.duration, n)
        return np.array([self.sample(float(t)).position for t in times]).reshape(n, 3)


class _FixedOrientationPath(Path):
    """A path whose orientation is held at ``start_quat`` (angular velocity 0)."""

    def __init__(self, duration: float, start_position: FloatArray, start_quat: FloatArray) -> None:
        super().__init__(duration)
        self.start_position = np.array(start_position, dtype=float)
        self.start_quat = np.array(start_quat, dtype=float)

    @abstractmethod
    def _position_velocity(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Position and velocity at a clamped time."""

    def sample(self, t: float) -> PathSample:
        """The target at time ``t`` (clamped to ``[0, duration]``); orientation fixed."""
        p, v = self._position_velocity(self._clamp(t))
        return PathSample(p, self.start_quat.copy(), v, np.zeros(3))


class HoldPath(_FixedOrientationPath):
    """Hold the start pose: ``p(t) = p0``, ``q(t) = q0``, zero velocities."""

    kind = "hold"

    def _position_velocity(self, t: float) -> tuple[FloatArray, FloatArray]:
        return self.start_position.copy(), np.zeros(3)


class LinePath(_FixedOrientationPath):
    """Straight line to ``end``: ``p(t) = p0 + s(t) (p_end - p0)``.

    ``dp/dt = (ds/dtau / T) (p_end - p0)``.
    """

    kind = "line"

    def __init__(self, duration: float, start_position: FloatArray, start_quat: FloatArray, end: FloatArray) -> None:
        super().__init__(duration, start_position, start_quat)
        self.end = np.array(end, dtype=float)

    def _position_velocity(self, t: float) -> tuple[FloatArray, FloatArray]:
        s, ds = quintic(t / self.duration)
        delta = self.end - self.start_position
        return self.start_position + s * delta, (ds / self.duration) * delta


class _PlanarCurvePath(_FixedOrientationPath):
    """A closed planar curve ``c + f(theta)`` with ``theta = 2 pi turns s(t)`` and a start blend.

    With ``d = p0 - (c + f(0))`` the offset of the start from the curve,

    ``p(t) = c + f(theta(t)) + (1 - b(t)) d``,
    ``dp/dt = f'(theta) dtheta/dt - db/dt d``,

    where ``dtheta/dt = 2 pi turns (ds/dtau) / T`` and ``b(t) = s(t / (BLEND_FRACTION T))``
    is the quintic scaling over the first 20 % of the duration (1 afterwards). If the
    start lies on the curve, ``d = 0`` and the blend has no effect; otherwise ``p(0) = p0``
    and the target joins the curve smoothly (zero velocity and acceleration at t = 0).
    """

    def __init__(
        self,
        duration: float,
        start_position: FloatArray,
        start_quat: FloatArray,
        *,
        center: FloatArray,
        u: FloatArray,
        normal: FloatArray,
        turns: float,
    ) -> None:
        super().__init__(duration, start_position, start_quat)
        self.center = np.array(center, dtype=float)
        self.normal = np.array(normal, dtype=float)
        self.u = np.array(u, dtype=float)
        self.v = np.cross(self.normal, self.u)
        self.turns = float(turns)
        f0, _ = self._curve(0.0)
        self.blend_offset = self.start_position - (self.center + f0)

    @abstractmethod
    def _curve(self, theta: float) -> tuple[FloatArray, FloatArray]:
        """``f(theta)`` relative to the center and ``df/dtheta``."""

    def _position_velocity(self, t: float) -> tuple[FloatArray, FloatArray]:
        s, ds = quintic(t / self.duration)
        omega = 2.0 * math.pi * self.turns
        f, df = self._curve(omega * s)
        tb = BLEND_FRACTION * self.duration
        b, db = quintic(t / tb)
        p = self.center + f + (1.0 - b) * self.blend_offset
        v = df * (omega * ds / self.duration) - (db / tb) * self.blend_offset
        return p, v


class CirclePath(_PlanarCurvePath):
    """Circle ``p(theta) = c + r (cos(theta) u + sin(theta) v)``, ``theta = 2 pi turns s(t)``.

    ``dp/dtheta = r (-sin(theta) u + cos(theta) v)``. ``(u, v, n)`` is right-handed, so the
    motion is counter-clockwise about the normal ``n``. ``theta = 0`` is the point
    ``c + r u``; see :func:`make_path` for how ``c`` and ``u`` follow from the spec, and
    :class:`_PlanarCurvePath` for the start blend.
    """

    kind = "circle"

    def __init__(
        self,
        duration: float,
        start_position: FloatArray,
        start_quat: FloatArray,
        *,
        center: FloatArray,
        u: FloatArray,
        normal: FloatArray,
        radius: float,
        turns: float = 1.0,
    ) -> None:
        self.radius = float(radius)
        super().__init__(duration, start_position, start_quat, center=center, u=u, normal=normal, turns=turns)

    def _curve(self, theta: float) -> tuple[FloatArray, FloatArray]:
        c, s = math.cos(theta), math.sin(theta)
        r = self.radius
        return r * (c * self.u + s * self.v), r * (-s * self.u + c * self.v)


class FigureEightPath(_PlanarCurvePath):
    """Lemniscate of Gerono ``p(theta) = c + a (sin(theta) u + sin(theta) cos(theta) v)``.

    ``dp/dtheta = a (cos(theta) u + cos(2 theta) v)``. The curve spans ``[-a, a]`` along
    ``u`` and ``[-a/2, a/2]`` along ``v`` and crosses its center at ``theta = 0, pi, 2 pi``.
    """

    kind = "figure-eight"

    def __init__(
        self,
        duration: float,
        start_position: FloatArray,
        start_quat: FloatArray,
        *,
        center: FloatArray,
        u: FloatArray,
        normal: FloatArray,
        size: float,
        turns: float = 1.0,
    ) -> None:
        self.size = float(size)
        super().__init__(duration, start_position, start_quat, center=center, u=u, normal=normal, turns=turns)

    def _curve(self, theta: float) -> tuple[FloatArray, FloatArray]:
        s, c = math.sin(theta), math.cos(theta)
        a = self.size
        return a * (s * self.u + s * c * self.v), a * (c * self.u + math.cos(2.0 * theta) * self.v)


class WaypointPath(Path):
    """Piecewise path through timed waypoints, starting from the start pose at ``t = 0``.

    Knots ``t_0 = 0 < t_1 < ... < t_N`` with poses ``(p_k, q_k)``, ``(p_0, q_0)`` the start.
    On segment ``k`` (``t_k <= t < t_{k+1}``), with ``tau = (t - t_k) / (t_{k+1} - t_k)``,
    ``s = s(tau)`` and ``sdot = (ds/dtau) / (t_{k+1} - t_k)``:

    * ``p(t) = p_k + s (p_{k+1} - p_k)``, ``dp/dt = sdot (p_{k+1} - p_k)``;
    * ``r_k = log(q_{k+1} * q_k^-1)`` (world-frame rotation vector, shortest arc),
      ``q(t) = exp(s r_k) * q_k`` (slerp), ``omega = sdot r_k`` (world frame).

    The stored quaternions are made sign-continuous (``q_{k+1} . q_k >= 0``), so a sampled
    quaternion equals the given waypoint orientation up to sign. After ``t_N`` the last
    pose is held until ``duration`` (and beyond), with zero velocities.
    """

    kind = "waypoints"

    def __init__(
        self,
        duration: float,
        times: Sequence[float],
        positions: Sequence[ArrayLike],
        quats: Sequence[ArrayLike],
    ) -> None:
        super().__init__(duration)
        self.times = [float(t) for t in times]
        if len(self.times) < 2 or len(positions) != len(self.times) or len(quats) != len(self.times):
            raise ValueError("times, positions and quats must have the same length >= 2 (start included)")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)) or self.times[0] != 0.0:
            raise ValueError("times must start at 0 and be strictly increasing")
        if self.times[-1] > self.duration:
            raise ValueError("the last waypoint time exceeds the duration")
        self.knot_positions = [np.array(p, dtype=float) for p in positions]
        self.knot_quats: list[FloatArray] = []
        for q in quats:
            qa = np.array(q, dtype=float)
            qa /= np.linalg.norm(qa)
            if self.knot_quats and float(qa @ self.knot_quats[-1]) < 0.0:
                qa = -qa
            self.knot_quats.append(qa)
        self.rotvecs = [
            quat_log(quat_mul(qb, _quat_conj(qa)))
            for qa, qb in zip(self.knot_quats, self.knot_quats[1:], strict=False)
        ]

    def sample(self, t: float) -> PathSample:
        """The target at time ``t`` (clamped to ``[0, duration]``)."""
        t = self._clamp(t)
        if t >= self.times[-1]:
            return PathSample(self.knot_positions[-1].copy(), self.knot_quats[-1].copy(), np.zeros(3), np.zeros(3))
        k = bisect.bisect_right(self.times, t) - 1
        t0, t1 = self.times[k], self.times[k + 1]
        s, ds = quintic((t - t0) / (t1 - t0))
        sdot = ds / (t1 - t0)
        pa, pb = self.knot_positions[k], self.knot_positions[k + 1]
        r = self.rotvecs[k]
        q = quat_mul(quat_exp(s * r), self.knot_quats[k])
        q /= np.linalg.norm(q)
        return PathSample(pa + s * (pb - pa), q, sdot * (pb - pa), sdot * r)


# --------------------------------------------------------------------------------------
# Spec validation and construction
# --------------------------------------------------------------------------------------


class _Validator:
    """Small helpers that raise :class:`ScenarioError` naming the offending field."""

    def __init__(self, source: str | None) -> None:
        self.source = source

    def error(self, field: str, message: str) -> ScenarioError:
        return ScenarioError(message, source=self.source, field=field)

    def number(self, value: Any, field: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise self.error(field, f"must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.error(field, f"must be finite, got {value!r}")
        return x

    def positive(self, value: Any, field: str) -> float:
        x = self.number(value, field)
        if x <= 0.0:
            raise self.error(field, f"must be > 0, got {value!r}")
        return x

    def vector(self, value: Any, field: str, n: int) -> FloatArray:
        if isinstance(value, np.ndarray):
            items: list[Any] = list(value.reshape(-1)) if value.ndim == 1 else [value]
        elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
            items = list(value)
        else:
            raise self.error(field, f"must be a list of {n} numbers, got {value!r}")
        if len(items) != n:
            raise self.error(field, f"must be a list of {n} numbers, got {len(items)} items")
        return np.array([self.number(x, f"{field}[{i}]") for i, x in enumerate(items)], dtype=float)

    def unit(self, value: Any, field: str, n: int) -> FloatArray:
        vec = self.vector(value, field, n)
        norm = float(np.linalg.norm(vec))
        if norm < 1e-9:
            raise self.error(field, f"must be nonzero, got {value!r}")
        return vec / norm

    def check_keys(self, table: Mapping[str, Any], allowed: set[str], prefix: str, what: str) -> None:
        for key in table:
            if key not in allowed:
                raise self.error(
                    f"{prefix}.{key}", f"unknown key for {what}; allowed keys: {', '.join(sorted(allowed))}"
                )


def _start_pose(start_position: ArrayLike, start_quat: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p0 = np.asarray(start_position, dtype=float)
    q0 = np.asarray(start_quat, dtype=float)
    if p0.shape != (3,) or not np.all(np.isfinite(p0)):
        raise DimensionError(f"start_position must be 3 finite numbers, got {start_position!r}")
    if q0.shape != (4,) or not np.all(np.isfinite(q0)) or float(np.linalg.norm(q0)) < 1e-9:
        raise DimensionError(f"start_quat must be 4 finite numbers, not all zero, got {start_quat!r}")
    return p0.copy(), q0 / np.linalg.norm(q0)


def make_path(
    spec: Mapping[str, Any],
    *,
    start_position: ArrayLike,
    start_quat: ArrayLike,
    source: str | None = None,
) -> Path:
    """Build a path from a ``[path]`` table, validating it.

    Spec keys (``type`` plus, per type; see :data:`ALLOWED_KEYS`):

    * ``hold``: ``duration``.
    * ``line``: ``duration``, exactly one of ``end`` (absolute 3-vector) or ``offset``
      (3-vector relative to the start, ``p_end = p0 + offset``).
    * ``circle``: ``duration``, ``radius > 0``, ``normal`` (nonzero 3-vector, normalised),
      optional ``center`` (3-vector), optional ``turns > 0`` (default 1).
      Without ``center``: ``(u, v) = in_plane_basis(n)`` (projection of world x, else y),
      ``c = p0 - r u``, so the circle passes through the start (``theta = 0``). With
      ``center``: ``u`` is the normalised in-plane projection of ``p0 - c`` (fixed
      fallback if degenerate); a start off the circle is blended onto it over the first
      20 % of the duration.
    * ``figure-eight``: ``duration``, ``size > 0`` (half-width ``a``), ``normal``, optional
      ``center``, optional ``turns > 0`` (default 1). ``(u, v) = in_plane_basis(n)``;
      without ``center``, ``c = p0`` (the curve starts at its crossing point); with
      ``center``, the start is blended onto the curve as for the circle.
    * ``waypoints``: ``points`` (non-empty list of tables ``{time, position, quat?}`` or
      ``{time, position, rpy?}``, times strictly increasing with the first > 0; ``quat`` is
      ``(w, x, y, z)``, normalised; ``rpy`` is roll-pitch-yaw in radians, extrinsic x-y-z;
      without either, the previous orientation is kept), optional ``duration`` (default:
      last waypoint time; if given, must be >= it). The path starts at the start pose.

    All numbers must be finite; ``duration`` must be > 0.

    Args:
        spec: the ``[path]`` table (e.g. parsed from TOML).
        start_position: ``(3,)`` start position of the end effector (world frame).
        start_quat: ``(4,)`` start orientation ``(w, x, y, z)`` (normalised here).
        source: name of the file the spec came from, for error messages.

    Returns:
        The path.

    Raises:
        ScenarioError: invalid spec; the message names the field, e.g.
            ``scenario.toml: [path].radius: must be > 0, got -1``.
        DimensionError: ``start_position`` / ``start_quat`` of the wrong shape.
    """
    val = _Validator(source)
    p0, q0 = _start_pose(start_position, start_quat)
    if not isinstance(spec, Mapping):
        raise val.error("[path]", f"must be a table, got {type(spec).__name__}")
    if "type" not in spec:
        raise val.error("[path].type", f"is required; one of {', '.join(PATH_TYPES)}")
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in PATH_TYPES:
        raise val.error("[path].type", f"must be one of {', '.join(PATH_TYPES)}, got {kind!r}")
    val.check_keys(spec, ALLOWED_KEYS[kind], "[path]", f"type '{kind}'")

    if kind == "waypoints":
        return _make_waypoints(spec, p0, q0, val)

    if "duration" not in spec:
        raise val.error("[path].duration", "is required")
    duration = val.positive(spec["duration"], "[path].duration")

    if kind == "hold":
        return HoldPath(duration, p0, q0)

    if kind == "line":
        has_end, has_offset = "end" in spec, "offset" in spec
        if has_end and has_offset:
            raise val.error("[path].offset", "give exactly one of [path].end (absolute) or [path].offset, not both")
        if not (has_end or has_offset):
            raise val.error("[path].end", "one of [path].end (absolute) or [path].offset (relative) is required")
        if has_end:
            end = val.vector(spec["end"], "[path].end", 3)
        else:
            end = p0 + val.vector(spec["offset"], "[path].offset", 3)
        return LinePath(duration, p0, q0, end)

    # circle / figure-eight
    size_key = "radius" if kind == "circle" else "size"
    if size_key not in spec:
        raise val.error(f"[path].{size_key}", "is required")
    size = val.positive(spec[size_key], f"[path].{size_key}")
    if "normal" not in spec:
        raise val.error("[path].normal", "is required")
    normal = val.unit(spec["normal"], "[path].normal", 3)
    turns = val.positive(spec["turns"], "[path].turns") if "turns" in spec else 1.0
    center = val.vector(spec["center"], "[path].center", 3) if "center" in spec else None

    if kind == "circle":
        if center is None:
            u, _ = in_plane_basis(normal)
            center = p0 - size * u
        else:
            u, _ = in_plane_basis(normal, preferred=p0 - center)
        return CirclePath(duration, p0, q0, center=center, u=u, normal=normal, radius=size, turns=turns)

    u, _ = in_plane_basis(normal)
    return FigureEightPath(
        duration, p0, q0, center=p0 if center is None else center, u=u, normal=normal, size=size, turns=turns
    )


def _make_waypoints(spec: Mapping[str, Any], p0: FloatArray, q0: FloatArray, val: _Validator) -> WaypointPath:
    if "points" not in spec:
        raise val.error("[path].points", "is required (a list of {time, position, quat?/rpy?} tables)")
    points = spec["points"]
    if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Sequence) or len(points) == 0:
        raise val.error("[path].points", "must be a non-empty list of {time, position, quat?/rpy?} tables")
    times, positions, quats = [0.0], [p0], [q0]
    for i, point in enumerate(points):
        prefix = f"[path].points[{i}]"
        if not isinstance(point, Mapping):
            raise val.error(prefix, f"must be a table {{time, position, quat?/rpy?}}, got {point!r}")
        val.check_keys(point, WAYPOINT_KEYS, prefix, "a waypoint")
        for key in ("time", "position"):
            if key not in point:
                raise val.error(f"{prefix}.{key}", "is required")
        t = val.number(point["time"], f"{prefix}.time")
        if t <= times[-1]:
            what = "> 0" if i == 0 else f"> the previous waypoint time {times[-1]:g}"
            raise val.error(f"{prefix}.time", f"must be {what} (strictly increasing), got {point['time']!r}")
        if "quat" in point and "rpy" in point:
            raise val.error(f"{prefix}.rpy", "give at most one of quat or rpy, not both")
        if "quat" in point:
            q = val.unit(point["quat"], f"{prefix}.quat", 4)
        elif "rpy" in point:
            q = rpy_to_quat(val.vector(point["rpy"], f"{prefix}.rpy", 3))
        else:
            q = quats[-1]
        times.append(t)
        positions.append(val.vector(point["position"], f"{prefix}.position", 3))
        quats.append(q)
    if "duration" in spec:
        duration = val.positive(spec["duration"], "[path].duration")
        if duration < times[-1]:
            raise val.error(
                "[path].duration", f"must be >= the last waypoint time {times[-1]:g}, got {spec['duration']!r}"
            )
    else:
        duration = times[-1]
    return WaypointPath(duration, times, positions, quats)
