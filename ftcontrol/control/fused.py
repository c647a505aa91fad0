"""The fused control step: the default configuration's step (``daqp``, the joint box and the
floor as its only limits, ``relative-maximin``, ``weighted-min`` or ``min-norm``) done in a
few compiled kernels (:mod:`ftcontrol.core.fast_step`) writing into buffers allocated once
per working set, and one direct ``daqp.solve`` on arrays laid out as
:func:`~ftcontrol.control.solvers.solve_daqp` lays out
:func:`~ftcontrol.control.problem.build_control_problem`'s problem (tested: the same QP).

It covers the common case only. :meth:`FusedStep.step` returns None, and the controller runs
its general step, whenever the floor is near (the floor rows come from mink), the task
Jacobian is rank deficient, or DAQP finds no solution that tracks the task (the general step
then takes its least-squares fallback).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import daqp
import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.limits import FloorLimit, JointBoxLimit
from ftcontrol.control.problem import EPIGRAPH_RATE_BOUND, EPIGRAPH_REGULARIZATION
from ftcontrol.control.strategies.ascent import MinNorm
from ftcontrol.control.strategies.maximin import RelativeMaximin, WeightedMin
from ftcontrol.core.fast import njit
from ftcontrol.core.fast_step import box_bounds, descendant_end, floor_near, measures_dr
from ftcontrol.core.measures import DEFAULT_ATOL, DEFAULT_RTOL, FaultTolerance

if TYPE_CHECKING:
    from ftcontrol.control.controller import ControlOutput, FaultTolerantController

__all__ = ["FusedStep", "daqp_arrays"]

FloatArray = NDArray[np.float64]

_DAQP_INF = 1e30


@njit(cache=True, nogil=True)
def _daqp_arrays(J, v, lb, ub, r, dr, a, prot, gain, speed, dt, Hq, f, A, bu, bl):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Fill DAQP's ``H, f, A, bupper, blower`` (sense fixed per working set): bounds, then
    the epigraph rows ``-a_i dr_i . qdot + delta <= (a_i r_i - min phi) / dt`` over the
    protected joints ``prot``, then the task rows ``J qdot = v``."""
    m, n = J.shape
    nr = prot.shape[0]
    nv = n + 1 if nr else n
    Hq[:, :] = 0.0
    for i in range(nv):
        Hq[i, i] = 1.0
    f[:] = 0.0
    A[:, :] = 0.0
    bl[:] = -_DAQP_INF
    for i in range(n):
        bu[i] = ub[i]
        bl[i] = lb[i]
    if nr:
        Hq[n, n] = EPIGRAPH_REGULARIZATION
        f[n] = -gain
        phi_min = np.inf
        istar = 0
        for j in range(nr):
            phi = a[prot[j]] * r[prot[j]]
            if phi < phi_min:
                phi_min = phi
                istar = j
        acc = 0.0
        ai = a[prot[istar]]
        for c in range(n):
            g = ai * dr[prot[istar], c]
            acc += g * g
        cap = speed * dt * math.sqrt(acc)
        d_hi = cap / dt if math.isfinite(cap) else EPIGRAPH_RATE_BOUND
        bl[n] = -EPIGRAPH_RATE_BOUND
        bu[n] = min(d_hi, EPIGRAPH_RATE_BOUND)
        for j in range(nr):
            i = prot[j]
            for c in range(n):
                A[j, c] = -(a[i] * dr[i, c])
            A[j, n] = 1.0
            bu[nv + j] = (a[i] * r[i] - phi_min) / dt
    for row in range(m):
        for c in range(n):
            A[nr + row, c] = J[row, c]
        bu[nv + nr + row] = v[row]


def daqp_arrays(
    J: FloatArray, v: FloatArray, lb: FloatArray, ub: FloatArray, r: FloatArray, dr: FloatArray, a: FloatArray,
    prot: NDArray[np.int64], gain: float, speed: float, dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.intc]]:
    """DAQP's ``(H, f, A, bupper, blower, sense)`` for the epigraph of ``min_{i in prot} a_i r_i``
    (no epigraph when ``prot`` is empty), in new arrays (the controller reuses its own)."""
    m, n = J.shape
    nr = prot.size
    nv = n + 1 if nr else n
    Hq, f, A = np.empty((nv, nv)), np.empty(nv), np.empty((nr + m, nv))
    bu, bl = np.empty(nv + nr + m), np.empty(nv + nr + m)
    sense = np.zeros(nv + nr + m, dtype=np.intc)
    sense[nv + nr :] = 5
    _daqp_arrays(J, v, lb, ub, r, dr, a, prot, gain, speed, dt, Hq, f, A, bu, bl)
    return Hq, f, A, bu, bl, sense


@njit(cache=True, nogil=True)
def _desired(pos, tp, tv, e_o, tw, kp, ko, rows, scale, v):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``v = S [v_t + K_p e_p; omega_t + K_o e_o]``; returns ``||e_p||``."""
    v6 = np.empty(6)
    ep2 = 0.0
    for e in range(3):
        ep = tp[e] - pos[e]
        ep2 += ep * ep
        v6[e] = tv[e] + kp * ep
        v6[3 + e] = tw[e] + ko * e_o[e]
    for a in range(rows.shape[0]):
        v[a] = v6[rows[a]] * scale[a]
    return math.sqrt(ep2)


@njit(cache=True, nogil=True)
def _solution(x, n, J, v, r, prot, tol):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``(qdot, ok, min_{i in prot} r_i)`` from DAQP's ``x``: ``qdot = x[:n]``; ``ok`` when it is
    finite and tracks the task, ``||J qdot - v|| <= tol (1 + ||v||)``; the minimum is NaN when
    some ``r_i`` is (as numpy's ``min``) and ``inf`` for an empty ``prot``."""
    xq = np.empty(n)
    ok = True
    for c in range(n):
        xq[c] = x[c]
        if not math.isfinite(x[c]):
            ok = False
    rr = 0.0
    vv = 0.0
    for a in range(J.shape[0]):
        acc = 0.0
        for c in range(n):
            acc += J[a, c] * xq[c]
        e = acc - v[a]
        rr += e * e
        vv += v[a] * v[a]
    if not math.sqrt(rr) <= tol * (1.0 + math.sqrt(vv)):
        ok = False
    mn = np.inf
    for j in range(prot.shape[0]):
        ri = r[prot[j]]
        if math.isnan(ri):
            return xq, ok, ri
        mn = min(mn, ri)
    return xq, ok, mn


class FusedStep:
    """The fused step of one controller (see the module docstring).

    Use :meth:`for_controller` (None when the controller's configuration is not covered).
    """

    def __init__(self, ctrl: FaultTolerantController) -> None:
        from ftcontrol.control.controller import ControlOutput

        self._out_cls = ControlOutput
        self.ctrl = ctrl
        kin = ctrl.kinematics
        self.box: JointBoxLimit = ctrl.limits[0]  # type: ignore[assignment]
        self.floor: FloorLimit | None = ctrl.limits[1] if len(ctrl.limits) > 1 else None  # type: ignore[assignment]
        if self.floor is not None:
            f = self.floor
            self._floor_args = (f.geoms, kin.model.geom_rbound, int(f.floor_id), float(f.limit.collision_detection_distance))
        self.epigraph = not isinstance(ctrl.strategy, MinNorm)
        self._jac = np.zeros((6, kin.model.nv))
        self._quat = np.empty(4)
        self._qinv = np.empty(4)
        self._dq = np.empty(4)
        self._eo = np.zeros(3)  # stays 0 for a position task (its rows never read it)
        self._v = np.empty(kin.m)
        self._has_ori = kin.task.has_orientation
        self.set_working()

    @classmethod
    def for_controller(cls, ctrl: FaultTolerantController) -> FusedStep | None:
        """A fused step, or None when ``ctrl``'s configuration is not one it covers."""
        lims = ctrl.limits
        ok = (
            ctrl.config.solver == "daqp"
            and type(ctrl.strategy) in (RelativeMaximin, WeightedMin, MinNorm)
            and len(lims) in (1, 2)
            and type(lims[0]) is JointBoxLimit
            and (len(lims) == 1 or type(lims[1]) is FloorLimit)
            and descendant_end(ctrl.kinematics._ancestor) is not None
        )
        return cls(ctrl) if ok else None

    def set_working(self) -> None:
        """Buffers and constants of the controller's current working set."""
        ctrl, kin = self.ctrl, self.ctrl.kinematics
        idx = ctrl._idx
        n, m = idx.size, kin.m
        self._dofw = kin.dof_ids[idx]
        end = descendant_end(kin._ancestor[np.ix_(idx, idx)])
        assert end is not None  # a subset of a serial chain is a serial chain
        self._end = end
        self._qposw = kin.qpos_ids[idx]
        self._vmax = self.box._vmax
        self._lo, self._hi = self.box._lo, self.box._hi
        self._lb, self._ub = np.empty(n), np.empty(n)
        epi = self.epigraph and n > m and ctrl._protect_any
        self._need_dr = epi
        self._prot = np.flatnonzero(ctrl._protect) if epi else np.zeros(0, dtype=np.int64)
        self._min_idx = np.flatnonzero(ctrl._protect) if ctrl._protect_any else np.zeros(0, dtype=np.int64)
        self._a = ctrl._weights_w.copy() if isinstance(ctrl.strategy, WeightedMin) else np.ones(n)
        nr = self._prot.size
        nv = n + 1 if nr else n
        self._Hq, self._f, self._A = np.empty((nv, nv)), np.empty(nv), np.empty((nr + m, nv))
        self._bu, self._bl = np.empty(nv + nr + m), np.empty(nv + nr + m)
        self._sense = np.zeros(nv + nr + m, dtype=np.intc)
        self._sense[nv + nr :] = 5

    def _orientation_error(self, data: mujoco.MjData, target_quat: FloatArray) -> FloatArray:
        quat, qinv, dq, e = self._quat, self._qinv, self._dq, self._eo
        mujoco.mju_mat2Quat(quat, data.site_xmat[self.ctrl.kinematics.site_id])
        mujoco.mju_negQuat(qinv, quat)
        mujoco.mju_mulQuat(dq, target_quat, qinv)
        mujoco.mju_quat2Vel(e, dq, 1.0)
        return e

    def step(
        self, data: mujoco.MjData, target_pos: FloatArray, target_quat: FloatArray, target_vel: FloatArray, target_angvel: FloatArray
    ) -> ControlOutput | None:
        """One control step, or None when the general step must run (module docstring)."""
        ctrl = self.ctrl
        kin, cfg = ctrl.kinematics, ctrl.config
        if self.floor is not None and floor_near(data.geom_xpos, *self._floor_args):
            return None
        sid = kin.site_id
        e_o = self._orientation_error(data, target_quat) if self._has_ori else self._eo
        v = self._v
        pos_err = _desired(data.site_xpos[sid], target_pos, target_vel, e_o, target_angvel, cfg.position_gain, cfg.orientation_gain, kin._rows, kin._row_scale, v)
        jac = self._jac
        mujoco.mj_jacSite(kin.model, data, jac[:3], jac[3:], sid)
        J, s, Vt, p, w, r, pinv, dr = measures_dr(jac, self._dofw, kin._rows, kin._row_scale, self._end, DEFAULT_RTOL, DEFAULT_ATOL, self._need_dr)
        if p < kin.m:
            return None
        lb, ub = self._lb, self._ub
        box_bounds(data.qpos, self._qposw, self._lo, self._hi, self._vmax, self.box.gain / cfg.dt, lb, ub)
        _daqp_arrays(J, v, lb, ub, r, dr, self._a, self._prot, cfg.gain, cfg.secondary_speed, cfg.dt, self._Hq, self._f, self._A, self._bu, self._bl)
        try:
            x, _, exitflag, _ = daqp.solve(self._Hq, self._f, self._A, self._bu, self._bl, self._sense, primal_start=None)
        except Exception:  # solver-side failure: the general step decides
            return None
        if exitflag <= 0 or x is None:
            return None
        xq, ok, min_r = _solution(x, J.shape[1], J, v, r, self._min_idx, 1e-6)
        if not ok:
            return None
        return self._output(xq, s, Vt, p, w, r, pos_err, min_r)

    def _output(self, xq: FloatArray, s: FloatArray, Vt: FloatArray, p: int, w: float, r: FloatArray, pos_err: float,
                min_r: float) -> ControlOutput:
        """The step's :class:`ControlOutput`; ``min_r`` is ``min r_i`` over the protected
        working joints (0 without redundancy or protected joints)."""
        ctrl = self.ctrl
        n_all = ctrl.kinematics.n
        ft = FaultTolerance(s, p, w, Vt[p:].T.copy(), r, r * w)
        if ctrl._full:
            qdot, r_all = xq, r.copy()
        else:
            qdot = np.zeros(n_all)
            qdot[ctrl._idx] = xq
            r_all = np.full(n_all, np.nan)
            r_all[ctrl._idx] = r
        if p == xq.shape[0] or not ctrl._protect_any:
            min_r = 0.0
        e = self._eo
        ori = math.sqrt(e @ e) if self._has_ori else float("nan")
        return self._out_cls(qdot, False, ft, r_all, pos_err, ori, float(min_r))  # type: ignore[no-any-return]
