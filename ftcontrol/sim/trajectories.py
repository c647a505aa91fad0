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

Path types (``[path]`` table of a scenario, see :mod:`ftcontrol.sim.path_specs`)
-------------------------------------------------------------------------------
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
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.sim.rotations import quat_conj, quat_exp, quat_log, quat_mul, rpy_to_quat

__all__ = [
    "BLEND_FRACTION",
    "CirclePath",
    "FigureEightPath",
    "HoldPath",
    "LinePath",
    "Path",
    "PathSample",
    "WaypointPath",
    "in_plane_basis",
    "quat_exp",
    "quat_log",
    "quat_mul",
    "quintic",
    "rpy_to_quat",
]

FloatArray = NDArray[np.float64]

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


def quintic_s(tau: FloatArray) -> FloatArray:
    """``s(tau)`` of :func:`quintic` for an array of normalised times (clamped to ``[0, 1]``)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)  # type: ignore[no-any-return]


# --------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------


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
        return self._positions_at(np.linspace(0.0, self.duration, n))

    def _positions_at(self, times: FloatArray) -> FloatArray:
        """``(n, 3)`` positions at clamped ``times`` (s); paths override it with array code
        (equal to :meth:`sample`'s positions to rounding)."""
        return np.array([self.sample(float(t)).position for t in times]).reshape(times.size, 3)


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

    def _positions_at(self, times: FloatArray) -> FloatArray:
        return np.tile(self.start_position, (times.size, 1))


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

    def _positions_at(self, times: FloatArray) -> FloatArray:
        s = quintic_s(times / self.duration)
        return self.start_position + s[:, None] * (self.end - self.start_position)  # type: ignore[no-any-return]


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

    def _curve_at(self, theta: FloatArray) -> FloatArray:
        """``(n, 3)`` ``f(theta)`` for an array of angles (default: :meth:`_curve` per angle)."""
        return np.array([self._curve(float(x))[0] for x in theta]).reshape(theta.size, 3)

    def _positions_at(self, times: FloatArray) -> FloatArray:
        s = quintic_s(times / self.duration)
        b = quintic_s(times / (BLEND_FRACTION * self.duration))
        f = self._curve_at(2.0 * math.pi * self.turns * s)
        return self.center + f + (1.0 - b)[:, None] * self.blend_offset  # type: ignore[no-any-return]


class CirclePath(_PlanarCurvePath):
    """Circle ``p(theta) = c + r (cos(theta) u + sin(theta) v)``, ``theta = 2 pi turns s(t)``.

    ``dp/dtheta = r (-sin(theta) u + cos(theta) v)``. ``(u, v, n)`` is right-handed, so the
    motion is counter-clockwise about the normal ``n``. ``theta = 0`` is the point
    ``c + r u``; see :class:`~ftcontrol.sim.path_specs.CircleSpec` for how ``c`` and ``u`` follow from the spec, and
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

    def _curve_at(self, theta: FloatArray) -> FloatArray:
        return self.radius * (np.cos(theta)[:, None] * self.u + np.sin(theta)[:, None] * self.v)  # type: ignore[no-any-return]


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

    def _curve_at(self, theta: FloatArray) -> FloatArray:
        s, c = np.sin(theta)[:, None], np.cos(theta)[:, None]
        return self.size * (s * self.u + s * c * self.v)  # type: ignore[no-any-return]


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
            quat_log(quat_mul(qb, quat_conj(qa)))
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
