"""Artificial joint limits that guarantee a path after any single locked-joint failure.

Roberts, Jamisola and Maciejewski (2007), Hoover et al. (IEEE T-ASE 2015) and Bader and
Maciejewski (2020) restrict each joint, *before* any failure, to an artificial range
``[a_i, b_i]`` inside its real range, chosen so that wherever joint ``i`` locks in that range,
the remaining joints can still reach the task. They certify a workspace region; here the
task is one path ``x(s)``, ``s in [0, 1]``, and the certificate says:

    for every joint i, every lock angle theta in [a_i, b_i] and every failure point s_k,
    every configuration the arm may have at s_k before the failure -- on the path, with
    q_i = theta and the other joints inside their artificial ranges -- continues: the
    reduced arm (q_i frozen) follows x(s) from s_k to 1 within the real joint limits.

The search (:func:`certify_limits`) is discrete and reproducible:

1. ``trace_points + 1`` targets at evenly spaced times of the path; the *nominal* motion is
   the full arm's damped-least-squares continuation through them from the start ``q0``
   (within the real limits). Its sweep ``[min_s q_i, max_s q_i]``, widened by ``margin`` and
   snapped outwards to a grid of spacing ``resolution``, is the smallest box ``B0``: any
   smaller box forbids the nominal motion.
2. A table, independent of the box: for every joint ``i``, every lock angle ``theta`` on the
   grid (the real range, or the sweep +- ``window``) and every failure point ``s_k``
   (``failure_points + 1`` of the targets), the reduced arm's inverse kinematics is solved
   from ``seeds`` starts (the nominal configuration with ``q_i = theta``, and seeded uniform
   draws within the real limits); each distinct solution is marked *viable* when the
   continuation from it through every later target converges (task error
   ``<= 1e-8`` in Jacobian units) with no joint jumping more than ``max_jump`` rad between
   targets (a jump means a branch change the controller could not follow).
3. A box ``B`` is certified for joint ``i`` when, for every grid angle in ``[a_i, b_i]`` and
   every failure point, (a) some solution is viable (the reduced arm can reach the rest of
   the path: needed when the joint locks off the path, as after a free swing) and (b) no
   non-viable solution has all its other joints inside ``B`` (the arm, on the path inside
   ``B`` before the failure, cannot be on a dead branch). Growing a box only
   adds cells and admissible configurations, so certification is monotone.
4. ``B0`` is grown one grid step at a time, sides in round-robin order (joint 1 low, joint 1
   high, joint 2 low, ...), a step being kept when every joint certified in ``B0`` stays
   certified, until no side can grow (a discrete coordinate ascent of the total width, in
   the spirit of Bader and Maciejewski's gradient ascent on the failure-tolerant area).

Where the reduced arm is non-redundant (the planar 3R under a 2-D task) its solutions are
finitely many and the seeds find them, so the table is exhaustive at the grid's resolution;
where it is redundant (the iiwa under the position task) the self-motion manifold is
sampled, and the certificate is as good as its samples. A joint that is not certified in
``B0`` (for example the elbow of the iiwa under the pose task, structurally intolerant)
is reported uncovered with the reason; its range is still grown with the others.

What the campaigns' certificate certifies (:data:`FT_SEARCH`, the settings of
``strategy = "ft-limits"``): a grid of ``resolution = 0.1`` rad, ``failure_points = 4``
(five failure points with the path's end), ``trace_points = 16``, ``seeds = 2`` and
``window = 0.6``: lock angles are tabulated, and the box may grow, only up to 0.6 rad beyond
the nominal sweep (rounded inwards to the grid). So:

* **sound** at those points: every grid angle of ``[a_i, b_i]`` at each of the five failure
  points passes step 3 (the planar oracle, ``tests/sim/test_ft_limits.py``, also finds no
  violation for these settings on a grid 5x finer and at 97 failure points);
* **maximal only where it says so**: :attr:`FTCertificate.bounds` tells, per side, why it
  stopped. A ``"certificate"`` side is maximal at the grid's resolution (one more step fails
  step 3; on the planar 3R the oracle finds a violation two steps out); a ``"window"`` side
  is where the search stopped looking and may be widened (on ``campaign_planar3r_ft.toml``
  4 of the 6 sides are ``"window"`` sides, and the oracle finds no violation two grid steps
  beyond them); a ``"real limit"`` side cannot grow;
* **exact membership**: a failure is ``guaranteed`` (:meth:`FTCertificate.contains`) only
  when the joint is covered and its lock angle lies in ``[a_i, b_i]`` with no tolerance.

The maximal box of the docs (every side ``"certificate"`` or ``"real limit"``) is what
``certify_limits(..., window=None)`` searches, at a higher cost (the whole real range is
tabulated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control import orientation_error
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import InputError
from ftcontrol.sim.trajectories import Path as TargetPath

__all__ = ["FT_SEARCH", "FTCertificate", "certify_limits", "LimitTable", "lock_table"]

FloatArray = NDArray[np.float64]

FT_SEARCH: dict[str, Any] = {"resolution": 0.1, "failure_points": 4, "trace_points": 16, "seeds": 2, "window": 0.6}
"""The search settings the simulation uses for ``strategy = "ft-limits"`` (a few seconds per
arm on one core). What they certify, and where the box is not maximal: the module docstring;
the tests check these settings and finer ones against a closed-form oracle."""

_TOL = 1e-8  # task error (Jacobian units) at which the inverse kinematics has converged
_MARGIN = 1e-3  # rad kept inside the real ranges by the inverse kinematics
_INSIDE = 1e-6  # rad slack when testing whether a configuration lies inside a box


@dataclass(frozen=True)
class FTCertificate:
    """Artificial joint limits and what they guarantee (see the module docstring).

    Attributes:
        joint_names: the arm's joints.
        ranges: ``(n, 2)`` artificial ranges ``[a_i, b_i]`` (rad), inside the real ones.
        real_ranges: ``(n, 2)`` the real ranges (rad).
        covered: per joint, whether a lock anywhere in its artificial range is certified.
        reasons: per joint, why it is not covered ("" when it is).
        resolution: lock-angle grid spacing checked (rad).
        failure_points: failure points checked along the path (plus its end).
        trace_points: path targets of each continuation after a lock.
        seeds: inverse-kinematics starts per (joint, angle, failure point).
        cells: (joint, angle, failure point) cells in the table.
        solutions: distinct reduced-arm solutions found; ``nonviable``: how many of them cannot
            continue (those the ranges must exclude).
        nominal_sweep: ``(n, 2)`` the nominal motion's joint sweep (rad).
        bounds: ``(n, 2)`` why each side of each range stopped growing: ``"certificate"``
            (one more grid step fails step 3: the side is maximal at the grid's
            resolution, for the failure points checked), ``"window"`` (the search's
            ``window`` ends there: the range may be extendable) or ``"real limit"`` (the
            grid ends at the joint's real limit); ``"none"`` without a nominal motion.
        window: the search window (rad beyond the nominal sweep; None: the real range).
    """

    joint_names: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...]
    real_ranges: tuple[tuple[float, float], ...]
    covered: tuple[bool, ...]
    reasons: tuple[str, ...]
    resolution: float
    failure_points: int
    trace_points: int
    seeds: int
    cells: int
    solutions: int
    nonviable: int
    nominal_sweep: tuple[tuple[float, float], ...]
    bounds: tuple[tuple[str, str], ...] = ()
    window: float | None = None

    @property
    def exists(self) -> bool:
        """Whether any joint is covered."""
        return any(self.covered)

    def contains(self, index: int, angle: float) -> bool:
        """Whether a lock of joint ``index`` at ``angle`` (rad) is guaranteed: the joint is
        covered and ``a_i <= angle <= b_i`` exactly. No tolerance: the table holds no lock
        angle outside ``[a_i, b_i]``, so a lock the servo lets overshoot the box limit, by
        however little, is not certified."""
        if not self.covered[index] or not math.isfinite(angle):
            return False
        lo, hi = self.ranges[index]
        return lo <= angle <= hi

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (radians)."""
        return {
            "joints": list(self.joint_names),
            "ranges": [list(r) for r in self.ranges],
            "real_ranges": [list(r) for r in self.real_ranges],
            "covered": list(self.covered),
            "reasons": list(self.reasons),
            "resolution": self.resolution,
            "failure_points": self.failure_points,
            "trace_points": self.trace_points,
            "seeds": self.seeds,
            "cells": self.cells,
            "solutions": self.solutions,
            "nonviable": self.nonviable,
            "nominal_sweep": [list(r) for r in self.nominal_sweep],
            "bounds": [list(b) for b in self.bounds],
            "window": self.window,
        }


def _ik_limits(kin: ArmKinematics) -> tuple[FloatArray, FloatArray]:
    """The joint range the inverse kinematics keeps to (rad): the real one, ``_MARGIN`` inside
    (``+-pi`` for an unlimited joint)."""
    rng = kin.range
    return (np.where(np.isfinite(rng[:, 0]), rng[:, 0] + _MARGIN, -math.pi),
            np.where(np.isfinite(rng[:, 1]), rng[:, 1] - _MARGIN, math.pi))


class _IK:
    """Damped-least-squares inverse kinematics of the arm with some joints frozen."""

    def __init__(self, kin: ArmKinematics) -> None:
        self.kin = kin
        self.data = mujoco.MjData(kin.model)
        self.lo, self.hi = _ik_limits(kin)
        self.rows = list(kin.task.rows)
        self.evals = 0

    def error_jacobian(self, q: FloatArray, pos: FloatArray, quat: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Task error ``S [(p* - p)/L; e_o]`` and task Jacobian ``(m, n)`` at ``q``."""
        kin, d = self.kin, self.data
        self.evals += 1
        kin.set_q(d, q)
        p, R = kin.site_pose(d)
        qt = np.empty(4)
        mujoco.mju_mat2Quat(qt, np.asarray(R, dtype=np.float64).reshape(-1))
        e6 = np.concatenate([(pos - p) / kin.scale, orientation_error(quat, qt)])
        return e6[self.rows], kin.jacobian(d)

    def solve(self, q: FloatArray, free: NDArray[np.bool_], pos: FloatArray, quat: FloatArray, iters: int = 60) -> FloatArray | None:
        """``q`` with its ``free`` joints moved onto the target, or None (no convergence)."""
        qq = np.clip(np.asarray(q, dtype=np.float64), self.lo, self.hi)
        history: list[float] = []
        for it in range(iters):
            e, J = self.error_jacobian(qq, pos, quat)
            err = float(e @ e)
            if err <= _TOL * _TOL:
                return qq
            history.append(err)
            if it >= 8 and err > 0.9 * history[-6]:  # stalled: unreachable or at a limit
                return None
            Jf = J[:, free]
            step = Jf.T @ np.linalg.solve(Jf @ Jf.T + 1e-8 * np.eye(Jf.shape[0]), e)
            norm = float(np.linalg.norm(step))
            if norm > 0.3:
                step *= 0.3 / norm
            qq[free] = np.clip(qq[free] + step, self.lo[free], self.hi[free])
        return None

    def follow(self, q: FloatArray, free: NDArray[np.bool_], targets: list[tuple[FloatArray, FloatArray]], max_jump: float) -> FloatArray | None:
        """Continue ``q`` through ``targets``; ``(len(targets), n)`` configurations or None
        when a target is missed or a joint jumps more than ``max_jump`` rad."""
        out = np.empty((len(targets), q.size))
        cur = q
        for s, (pos, quat) in enumerate(targets):
            nxt = self.solve(cur, free, pos, quat)
            if nxt is None or float(np.max(np.abs(nxt - cur))) > max_jump:
                return None
            out[s] = cur = nxt
        return out


@dataclass(frozen=True)
class LimitTable:
    """Reduced-arm solutions of every lock cell (step 2 of the module docstring).

    Attributes:
        grid: per joint, ``(G_i,)`` lock angles (rad, spacing ``resolution``).
        config: ``(M, n)`` pre-failure configurations found (``q_i = theta``, on the path).
        joint, cell, point: ``(M,)`` the locked joint, its grid index and the failure point.
        viable: ``(M,)`` whether the continuation from it succeeds.
        nominal: ``(T + 1, n)`` the nominal motion at the targets.
        cells: how many (joint, angle, failure point) cells were solved.
        dead: ``(D, 3)`` (joint, grid index, failure point) of the cells with no viable
            solution: a lock there leaves the rest of the path out of reach whatever the
            configuration at the failure.
    """

    grid: tuple[FloatArray, ...]
    config: FloatArray
    joint: NDArray[np.int64]
    cell: NDArray[np.int64]
    point: NDArray[np.int64]
    viable: NDArray[np.bool_]
    nominal: FloatArray
    cells: int
    dead: NDArray[np.int64]


def _targets(path: TargetPath, count: int) -> list[tuple[FloatArray, FloatArray]]:
    out = []
    for t in np.linspace(0.0, path.duration, count + 1):
        smp = path.sample(float(t))
        out.append((np.asarray(smp.position, dtype=np.float64), np.asarray(smp.quat, dtype=np.float64)))
    return out


def _grids(kin: ArmKinematics, ik: _IK, nominal: FloatArray, resolution: float, window: float | None) -> tuple[FloatArray, ...]:
    """Lock-angle grids: multiples of ``resolution`` within the real range (or the nominal
    sweep +- ``window``)."""
    grids = []
    for i in range(kin.n):
        lo, hi = ik.lo[i], ik.hi[i]
        if window is not None:
            lo, hi = max(lo, nominal[:, i].min() - window), min(hi, nominal[:, i].max() + window)
        g = np.arange(math.ceil(lo / resolution), math.floor(hi / resolution) + 1) * resolution
        grids.append(g[(g >= ik.lo[i]) & (g <= ik.hi[i])])
    return tuple(grids)


def lock_table(
    kin: ArmKinematics, path: TargetPath, q0: FloatArray, *, resolution: float = 0.05, failure_points: int = 16,
    trace_points: int = 48, seeds: int = 4, max_jump: float = 0.35, window: float | None = None, seed: int = 0,
) -> LimitTable | None:
    """The table of step 2 (module docstring), or None when the arm cannot follow the path
    from ``q0`` within its real limits (no nominal motion)."""
    if trace_points % failure_points:
        raise InputError(f"trace_points ({trace_points}) must be a multiple of failure_points ({failure_points})", field="trace_points")
    ik = _IK(kin)
    targets = _targets(path, trace_points)
    every = np.ones(kin.n, dtype=bool)
    q_start = ik.solve(np.asarray(q0, dtype=np.float64), every, *targets[0])
    if q_start is None:
        return None
    rest = ik.follow(q_start, every, targets[1:], max_jump)
    if rest is None:
        return None
    nominal = np.vstack([q_start, rest])
    grids = _grids(kin, ik, nominal, resolution, window)
    rng = np.random.default_rng(seed)
    rows: list[tuple[FloatArray, int, int, int, bool]] = []
    dead: list[tuple[int, int, int]] = []  # cells with no viable solution at all
    cells = 0
    stride = trace_points // failure_points
    for i in range(kin.n):
        free = every.copy()
        free[i] = False
        previous: dict[int, list[FloatArray]] = {}
        for g, theta in enumerate(grids[i]):
            branches: list[tuple[int, FloatArray]] = []  # (start point, continuation) of viable tails
            for k in range(0, trace_points + 1, stride):
                cells += 1
                starts = [nominal[k].copy(), *previous.get(k, [])]
                sols = _cell_solutions(ik, free, i, float(theta), starts, targets[k], seeds, rng)
                previous[k] = sols
                oks = [_viable(ik, free, sol, k, targets, branches, max_jump) for sol in sols]
                rows.extend((sol, i, g, k, ok) for sol, ok in zip(sols, oks))
                if not any(oks):
                    dead.append((i, g, k))
    dead_arr = np.array(dead, dtype=np.int64).reshape(-1, 3)
    if not rows:
        empty = np.zeros(0, dtype=np.int64)
        return LimitTable(grids, np.zeros((0, kin.n)), empty, empty, empty, np.zeros(0, dtype=bool), nominal, cells, dead_arr)
    return LimitTable(
        grids, np.array([r[0] for r in rows]), np.array([r[1] for r in rows], dtype=np.int64),
        np.array([r[2] for r in rows], dtype=np.int64), np.array([r[3] for r in rows], dtype=np.int64),
        np.array([r[4] for r in rows], dtype=bool), nominal, cells, dead_arr,
    )


def _cell_solutions(
    ik: _IK, free: NDArray[np.bool_], i: int, theta: float, starts: list[FloatArray], target: tuple[FloatArray, FloatArray],
    seeds: int, rng: np.random.Generator,
) -> list[FloatArray]:
    """Distinct reduced-arm solutions at one target with ``q_i = theta``, from ``starts`` (the
    nominal configuration and the previous angle's solutions) and ``seeds - 1`` draws."""
    starts = [q.copy() for q in starts] + [rng.uniform(ik.lo, ik.hi) for _ in range(seeds - 1)]
    found: list[FloatArray] = []
    for q in starts:
        q[i] = theta
        sol = ik.solve(q, free, *target)
        if sol is not None and all(float(np.max(np.abs(sol - f))) > 1e-4 for f in found):
            found.append(sol)
    return found


def _viable(
    ik: _IK, free: NDArray[np.bool_], sol: FloatArray, k: int, targets: list[tuple[FloatArray, FloatArray]],
    branches: list[tuple[int, FloatArray]], max_jump: float,
) -> bool:
    """Whether the reduced arm continues from ``sol`` at target ``k`` to the end; a solution
    on an already traced viable tail is viable without a new trace."""
    for start, tail in branches:
        if start <= k and float(np.max(np.abs(tail[k - start] - sol))) < 1e-3:
            return True
    rest = ik.follow(sol, free, targets[k + 1 :], max_jump)
    if rest is None:
        return False
    branches.append((k, np.vstack([sol, rest])))
    return True


def _uncovered(table: LimitTable, box_idx: NDArray[np.int64], candidates: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """Per joint, whether box ``box_idx`` (``(n, 2)`` grid indices, inclusive) fails step 3:
    a non-viable solution of a lock inside the joint's range with the others inside the box."""
    n = box_idx.shape[0]
    bad = np.zeros(n, dtype=bool)
    for i, g, _ in table.dead:
        if box_idx[i, 0] <= g <= box_idx[i, 1]:
            bad[i] = True
    sel = ~table.viable if candidates is None else candidates
    if not sel.any():
        return bad
    cfg, joint, cell = table.config[sel], table.joint[sel], table.cell[sel]
    lo = np.array([table.grid[j][box_idx[j, 0]] for j in range(n)]) - _INSIDE
    hi = np.array([table.grid[j][box_idx[j, 1]] for j in range(n)]) + _INSIDE
    inside = (cfg >= lo) & (cfg <= hi)
    for i in range(n):
        rows = joint == i
        if not rows.any():
            continue
        others = np.delete(inside[rows], i, axis=1).all(axis=1)
        in_range = (cell[rows] >= box_idx[i, 0]) & (cell[rows] <= box_idx[i, 1])
        bad[i] |= bool((others & in_range).any())
    return bad


def _initial_box(table: LimitTable, margin: float) -> NDArray[np.int64] | None:
    """Grid indices of the nominal sweep +- ``margin`` snapped outwards (None when a sweep
    leaves its grid)."""
    box = np.zeros((len(table.grid), 2), dtype=np.int64)
    for j, g in enumerate(table.grid):
        lo, hi = table.nominal[:, j].min() - margin, table.nominal[:, j].max() + margin
        below, above = np.flatnonzero(g <= lo), np.flatnonzero(g >= hi)
        box[j, 0] = below[-1] if below.size else 0
        box[j, 1] = above[0] if above.size else g.size - 1
        if g.size == 0 or g[box[j, 0]] > table.nominal[:, j].min() or g[box[j, 1]] < table.nominal[:, j].max():
            return None
    return box


def _grow(table: LimitTable, box: NDArray[np.int64], keep: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Step 4: grow the sides one grid step at a time, round-robin, while every joint in
    ``keep`` stays certified."""
    box = box.copy()
    sizes = np.array([g.size for g in table.grid])
    active = [(j, s) for j in range(box.shape[0]) for s in (0, 1)]
    nonviable = ~table.viable
    while active:
        still = []
        for j, s in active:
            trial = box.copy()
            trial[j, s] += -1 if s == 0 else 1
            if not 0 <= trial[j, s] < sizes[j]:
                continue
            if (_uncovered(table, trial, nonviable) & keep).any():
                continue
            box = trial
            still.append((j, s))
        active = still
    return box


def certify_limits(
    kin: ArmKinematics, path: TargetPath, q0: FloatArray, *, resolution: float = 0.05, failure_points: int = 16,
    trace_points: int = 48, seeds: int = 4, max_jump: float = 0.35, margin: float = 0.02, window: float | None = None,
    seed: int = 0,
) -> FTCertificate:
    """Search artificial joint limits for ``path`` from ``q0`` (module docstring, steps 1-4).

    Args:
        kin: the arm and its task.
        path: the end-effector target path.
        q0: ``(n,)`` the start configuration (rad).
        resolution: lock-angle grid spacing (rad).
        failure_points: failure points along the path (its end is one more).
        trace_points: targets per path (a multiple of ``failure_points``).
        seeds: inverse-kinematics starts per cell (the nominal one and ``seeds - 1`` draws).
        max_jump: largest joint change between consecutive targets (rad).
        margin: rad added to the nominal sweep for the initial box.
        window: grow at most this far (rad) beyond the nominal sweep (None: the real range).
        seed: seeds the draws.

    Returns:
        the certificate; with no nominal motion, every joint uncovered and the real ranges.
    """
    if not resolution > 0 or seeds < 1 or failure_points < 1:
        raise InputError("resolution must be > 0, seeds and failure_points >= 1", field="ft_limits")
    real = tuple((float(a), float(b)) for a, b in kin.range)
    table = lock_table(kin, path, q0, resolution=resolution, failure_points=failure_points, trace_points=trace_points,
                       seeds=seeds, max_jump=max_jump, window=window, seed=seed)
    box = None if table is None else _initial_box(table, margin)
    if table is None or box is None:
        why = "the arm cannot follow the path from its start within its real limits"
        return FTCertificate(kin.joint_names, real, real, (False,) * kin.n, (why,) * kin.n, resolution, failure_points,
                             trace_points, seeds, 0, 0, 0, real, (("none", "none"),) * kin.n, window)
    bad0 = _uncovered(table, box)
    box = _grow(table, box, ~bad0)
    reasons = tuple(_reason(kin, table, i) if bad0[i] else "" for i in range(kin.n))
    ranges = tuple((float(table.grid[j][box[j, 0]]), float(table.grid[j][box[j, 1]])) for j in range(kin.n))
    sweep = tuple((float(table.nominal[:, j].min()), float(table.nominal[:, j].max())) for j in range(kin.n))
    return FTCertificate(kin.joint_names, ranges, real, tuple(bool(not b) for b in bad0), reasons, resolution,
                         failure_points, trace_points, seeds, table.cells, int(table.viable.size),
                         int((~table.viable).sum()), sweep, _bounds(table, box, resolution, _ik_limits(kin)), window)


def _bounds(table: LimitTable, box: NDArray[np.int64], resolution: float,
            limits: tuple[FloatArray, FloatArray]) -> tuple[tuple[str, str], ...]:
    """Why each side of ``box`` stopped (see :attr:`FTCertificate.bounds`): a side inside its
    grid was refused by step 3; a side at its grid's end stopped at the real limit when one
    more grid step would leave the real range, else at the search window."""
    out = []
    for j, g in enumerate(table.grid):
        lo_side = "certificate" if box[j, 0] > 0 else (
            "real limit" if g[0] - resolution < limits[0][j] else "window")
        hi_side = "certificate" if box[j, 1] < g.size - 1 else (
            "real limit" if g[-1] + resolution > limits[1][j] else "window")
        out.append((lo_side, hi_side))
    return tuple(out)


def _reason(kin: ArmKinematics, table: LimitTable, i: int) -> str:
    """Why joint ``i`` has no certified range around the nominal motion."""
    structural = i in kin.structurally_intolerant()
    rows = (table.joint == i) & ~table.viable
    dead = int((table.dead[:, 0] == i).sum())
    msg = (f"a lock of {kin.joint_names[i]} within its nominal sweep leaves the rest of the path out of reach "
           f"({int(rows.sum())} non-viable solutions, {dead} cells without any)")
    return msg + ("; the joint is structurally intolerant under this task (r_i = 0 everywhere)" if structural else "")
