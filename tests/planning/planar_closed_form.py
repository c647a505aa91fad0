"""Closed-form truth for the equal-link planar 3R (unit links, base at the origin) under a
2-D position task, independent of ftcontrol's planner and oracle:

* :func:`closed_form` -- the reduced arm's branches after a lock (the law of cosines,
  tests/sim/test_ft_limits.py), within the real range less the oracle's 1 mrad;
* :func:`lock_viable` -- a lock at a configuration survives when its closed-form branch
  exists at every later point with no jump;
* :func:`manifold` -- the self-motion manifold at a point, in closed form: for each angle
  ``phi`` of the last link the wrist is ``p - (cos phi, sin phi)`` and the 2R inverse
  kinematics gives two elbows;
* :func:`tolerant_motion_exists` -- dynamic programming over that manifold sampled on a
  ``phi`` grid: is there a motion from ``q0`` through every point, within the speed limits,
  every configuration of which survives every single lock?
"""

from __future__ import annotations

import math
import sys

import numpy as np
from conftest import ROOT

sys.path.insert(0, str(ROOT / "tests" / "sim"))
from test_ft_limits import LIM, branches  # noqa: E402  (the closed-form planar 3R oracle)

MARGIN = 1e-3  # the oracle keeps 1 mrad inside the real range: so does the closed form here


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def closed_form(i: int, theta: float, p: np.ndarray) -> dict[int, np.ndarray]:
    """The closed-form branches of a lock of joint ``i`` at ``theta`` reaching ``p``."""
    return {s: q for s, q in branches(i, theta, p).items() if np.all(np.abs(q) <= LIM - MARGIN)}


def lock_viable(q: np.ndarray, i: int, points: np.ndarray, k: int, max_jump: float) -> bool | None:
    """Whether the lock of joint ``i`` in ``q`` (at point ``k``) survives: the closed-form
    branch through ``q`` exists at every later point with moves <= ``max_jump``; None when
    ``q`` is on no branch (not on the path)."""
    sols = closed_form(i, float(q[i]), points[k])
    near = [s for s, b in sols.items() if np.max(np.abs(b - q)) < 1e-3]
    if not near:
        return None
    cur = sols[near[0]]
    for j in range(k + 1, len(points)):
        nxt = closed_form(i, float(q[i]), points[j]).get(near[0])
        if nxt is None or float(np.max(np.abs(nxt - cur))) > max_jump:
            return False
        cur = nxt
    return True


def manifold(p: np.ndarray, phis: np.ndarray) -> np.ndarray:
    """``(M, 3)`` configurations reaching ``p`` with the last link at the angles ``phis``
    (both elbows), within the real range less 1 mrad."""
    out = []
    for phi in phis:
        w = p - np.array([math.cos(phi), math.sin(phi)])
        d2 = float(w @ w)
        c = (d2 - 2.0) / 2.0
        if abs(c) > 1.0:
            continue
        for sgn in (1, -1):
            q2 = sgn * math.acos(c)
            q1 = math.atan2(w[1], w[0]) - math.atan2(math.sin(q2), 1 + math.cos(q2))
            q = np.array([_wrap(q1), q2, _wrap(phi - q1 - q2)])
            if np.all(np.abs(q) <= LIM - MARGIN):
                out.append(q)
    return np.array(out).reshape(-1, 3)


def tolerant_motion_exists(q0: np.ndarray, points: np.ndarray, bound: np.ndarray, max_jump: float,
                           grid: int = 180) -> bool:
    """Dynamic programming over the closed-form manifold (``grid`` angles of the last link):
    a motion from ``q0`` through every point, moving each joint at most ``bound`` (rad) per
    step, whose every configuration survives the lock of every joint."""
    phis = np.linspace(-math.pi, math.pi, grid, endpoint=False)
    alive = np.array([q0])
    if not all(lock_viable(q0, i, points, 0, max_jump) for i in range(3)):
        return False
    for k in range(1, len(points)):
        nodes = manifold(points[k], phis)
        ok = [q for q in nodes if np.any(np.all(np.abs(alive - q) <= bound + 0.5 * (2 * math.pi / grid) * 2, axis=1))
              and all(lock_viable(q, i, points, k, max_jump) for i in range(3))]
        if not ok:
            return False
        alive = np.array(ok)
    return True
