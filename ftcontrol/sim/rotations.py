"""Quaternion helpers, MuJoCo order ``(w, x, y, z)``, thin wrappers around MuJoCo's ``mju_*``
functions where these give the same numbers.

* :func:`quat_mul` is ``mju_mulQuat``, :func:`quat_conj` ``mju_negQuat`` (the inverse of a
  unit quaternion), :func:`rpy_to_quat` ``mju_euler2Quat(..., "XYZ")`` (extrinsic x-y-z;
  bit-identical to the former hand-written product ``qz(yaw) * qy(pitch) * qx(roll)``).
* :func:`quat_exp` is ``mju_axisAngle2Quat`` on ``(r / |r|, |r|)``.
* :func:`quat_log` stays hand-written: ``mju_quat2Vel`` wraps angles above pi to the
  opposite direction and replaces a tiny vector part by the x axis, while the waypoint
  paths need the exact inverse of :func:`quat_exp` (for any angle) and a smooth limit at
  the identity.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["quat_conj", "quat_exp", "quat_log", "quat_mul", "rpy_to_quat"]

FloatArray = NDArray[np.float64]


def quat_mul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of quaternions ``(w, x, y, z)`` (rotation ``b`` then ``a``)."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def quat_conj(q: ArrayLike) -> FloatArray:
    """Conjugate ``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    out = np.empty(4)
    mujoco.mju_negQuat(out, np.asarray(q, dtype=float))
    return out


def quat_exp(rotvec: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation vector ``r = angle * axis``:
    ``exp(r) = (cos(|r|/2), sin(|r|/2) r / |r|)``, the identity for ``r = 0``."""
    r = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    out = np.empty(4)
    mujoco.mju_axisAngle2Quat(out, r / angle, angle)
    return out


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
    out = np.empty(4)
    mujoco.mju_euler2Quat(out, np.asarray(rpy, dtype=float).reshape(3), "XYZ")
    return out
