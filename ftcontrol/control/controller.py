"""The fault-tolerant resolved-rate controller: one QP per control step.

At each step (period ``dt = 1/rate`` s) the controller reads the arm's state, asks its
strategy for QP terms (:mod:`ftcontrol.control.strategies`), asks each limit for its rows
(:mod:`ftcontrol.control.limits`), builds the problem (:mod:`ftcontrol.control.problem`)

    minimise    1/2 ||qdot||^2 + strategy terms
    subject to  J qdot = v,   limits

with ``J`` the scaled task Jacobian of the working joints and ``v = S [v_target + K_p e_p;
omega_target + K_o e_o]`` the desired task velocity (``e_p`` position error in metres,
``e_o`` orientation error as a rotation vector in radians, world frame, ``S`` the task's
row selection and ``1/L`` scaling), and solves it (:mod:`ftcontrol.control.solvers`).

If that QP is infeasible (a limit, a singularity, too few joints left), the controller
degrades to damped least-squares tracking with the task residual as a penalised slack,
and if even that fails it returns zero velocity. It never fails to return a command.
Locked joints, once known (:meth:`FaultTolerantController.mark_locked`), are excluded and
every measure is recomputed over the joints still working.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.config import ControllerConfig
from ftcontrol.control.fused import FusedStep
from ftcontrol.control.limits import FloorLimit, JointBoxLimit, Limit, WorkingJoints, combine_constraints
from ftcontrol.control.problem import build_control_problem, build_slack_problem
from ftcontrol.control.solvers import WarmOSQP, solve_control_problem, solve_daqp
from ftcontrol.control.strategies import FTLimits, StrategyContext, StrategyTerms, make_strategy
from ftcontrol.core import fast
from ftcontrol.core.gradients import GradientLike, LazyGradient
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.core.measures import FaultTolerance, fault_tolerance
from ftcontrol.errors import InputError

__all__ = ["ControlOutput", "FaultTolerantController", "orientation_error"]

FloatArray = NDArray[np.float64]


class ControlOutput(NamedTuple):
    """Result of one control step.

    Attributes:
        qdot: ``(n,)`` commanded velocity of every arm joint (0 for joints known locked).
        slack: True if the task QP was infeasible and the fallback was used.
        measures: fault-tolerance measures of the working joints' Jacobian.
        r: ``(n,)`` ``r_i`` of every joint over the working joints (NaN for locked ones).
        pos_err: position error norm (m); ori_err: orientation error angle (rad, NaN if
            the task has no orientation).
        min_r: ``min r_i`` over the working joints that are not structurally intolerant
            (0 when no redundancy is left).
    """

    qdot: FloatArray
    slack: bool
    measures: FaultTolerance
    r: FloatArray
    pos_err: float
    ori_err: float
    min_r: float


def orientation_error(target_quat: FloatArray, quat: FloatArray) -> FloatArray:
    """Rotation vector ``e_o`` (rad, world frame) that rotates ``quat`` onto ``target_quat``:
    ``exp([e_o]x) R(quat) = R(target_quat)``."""
    qinv = np.empty(4)
    mujoco.mju_negQuat(qinv, quat)
    dq = np.empty(4)
    mujoco.mju_mulQuat(dq, target_quat, qinv)
    e = np.empty(3)
    mujoco.mju_quat2Vel(e, dq, 1.0)
    return e


@dataclass
class FaultTolerantController:
    """Resolved-rate QP controller over the working joints of an arm.

    Args:
        kinematics: the arm's task kinematics.
        config: controller parameters.
        velocity_limits: ``(n,)`` joint speed limits (rad/s).
        extra_limits: more limits (objects with the :class:`~ftcontrol.control.limits.Limit`
            methods) added to the joint box and the floor.
        reference: use the plain numpy references everywhere (kinematic Hessian,
            :class:`~ftcontrol.core.gradients.LazyGradient`, qpsolvers) instead of the fast
            path (compiled kernels of :mod:`ftcontrol.core.fast`, DAQP called directly for
            the default solver). The fast path is tested equal to it; it is also what runs
            when numba is not installed.

    Attributes:
        limits: every limit the controller adds up: the joint box, the floor (when the
            model has one and ``config.floor_avoidance``), then ``extra_limits``.
        working: ``(n,)`` bool, the joints the controller commands.
        slack_solves: steps that used the least-squares fallback.
    """

    kinematics: ArmKinematics
    config: ControllerConfig
    velocity_limits: FloatArray
    extra_limits: Sequence[Limit] = ()
    reference: bool = False
    working: NDArray[np.bool_] = field(init=False)
    slack_solves: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        kin = self.kinematics
        n = kin.n
        box = JointBoxLimit(kin, self.velocity_limits, self.config.limit_gain)
        self.velocity_limits = box.velocity_limits
        self.working = np.ones(n, dtype=bool)
        self.strategy = make_strategy(self.config.strategy)
        if isinstance(self.strategy, FTLimits):
            self.strategy = FTLimits(make_strategy(self.config.ft_secondary))
        w = self.config.weights
        if w is not None and len(w) != n:
            raise InputError(f"needs {n} weights (one per joint: {', '.join(kin.joint_names)}), got {len(w)}", field="weights")
        self.weights = np.ones(n) if w is None else np.asarray(w, dtype=np.float64)
        floor = (
            FloorLimit.for_model(kin, self.config.floor_margin, constant_shape=self.config.solver == "osqp")
            if self.config.floor_avoidance
            else None
        )
        self.limits: list[Limit] = [box, *([floor] if floor is not None else []), *self.extra_limits]
        self._fast = fast.AVAILABLE and not self.reference
        self._solve = solve_daqp if self._fast and self.config.solver == "daqp" else None
        self._v6 = np.zeros(6)
        self._quat = np.empty(4)
        self._structural_cache: dict[bytes, tuple[int, ...]] = {}
        self._fused: FusedStep | None = None
        self._update_sets()
        self._fused = FusedStep.for_controller(self) if self._fast and not self.extra_limits else None

    def _update_sets(self) -> None:
        """Recompute the working indices, the structural set and the protect mask."""
        kin = self.kinematics
        self._idx = np.flatnonzero(self.working)
        self.structural: tuple[int, ...] = self._structural()
        self._protect = ~np.isin(self._idx, self.structural)
        self._protect_all = bool(self._protect.all())
        self._protect_any = bool(self._protect.any())
        self._full = bool(self._idx.size == kin.n)
        self._weights_w = self.weights[self._idx]
        working = WorkingJoints(self._idx, kin.qpos_ids[self._idx], kin.dof_ids[self._idx])
        for lim in self.limits:
            lim.set_working(working)
        self._osqp_task = WarmOSQP()
        self._osqp_slack = WarmOSQP()
        if self._fused is not None:
            self._fused.set_working()

    def _structural(self) -> tuple[int, ...]:
        key = self.working.tobytes()
        if key not in self._structural_cache:
            self._structural_cache[key] = self.kinematics.structurally_intolerant(self.working)
        return self._structural_cache[key]

    def mark_locked(self, index: int) -> None:
        """Tell the controller that joint ``index`` is locked: it is excluded from now on."""
        self.working[index] = False
        self._update_sets()

    # ------------------------------------------------------------------ one step
    def desired_task_velocity(
        self, pos: FloatArray, quat: FloatArray, target_pos: FloatArray, target_quat: FloatArray,
        target_vel: FloatArray, target_angvel: FloatArray,
    ) -> tuple[FloatArray, float, float]:
        """``v = S [v_t + K_p e_p; omega_t + K_o e_o]`` and the error norms (m, rad)."""
        e_p = target_pos - pos
        e_o = orientation_error(target_quat, quat)
        v6 = self._v6
        v6[:3] = target_vel + self.config.position_gain * e_p
        v6[3:] = target_angvel + self.config.orientation_gain * e_o
        v = v6[self.kinematics._row_sel] * self.kinematics._row_scale
        ori = math.sqrt(e_o @ e_o) if self.kinematics.task.has_orientation else float("nan")
        return v, math.sqrt(e_p @ e_p), ori

    def _measures_and_terms(self, J6: FloatArray) -> tuple[FloatArray, FaultTolerance, StrategyTerms]:
        """Task Jacobian of the working joints, its measures and the strategy's QP terms
        (compiled kernels unless :attr:`reference`)."""
        kin, cfg, idx = self.kinematics, self.config, self._idx
        strat = self.strategy
        gradient = strat.uses_gradient and idx.size > kin.m
        if gradient and self._fast:
            J_all, H_all = fast.task_jacobian_hessian(J6, kin._rows, kin._row_scale, kin._ancestor)
        else:
            J_all = J6[kin._row_sel] * kin._row_scale_j
        J = J_all if self._full else J_all[:, idx]
        if not gradient:
            return J, fault_tolerance(J), StrategyTerms(np.zeros(idx.size))
        if not self._fast:
            H_all = kin.task_hessian(J6)
        H = H_all if self._full else H_all[idx][:, :, idx]
        grad: GradientLike = fast.FastGradient(J, H) if self._fast else LazyGradient(J, H)
        ctx = StrategyContext(grad, cfg.dt, cfg.gain, cfg.softmin_beta, self._weights_w, self._protect, cfg.secondary_speed, H)
        return J, grad.measures, strat.qp_terms(ctx)

    def step(
        self,
        data: mujoco.MjData,
        target_pos: FloatArray,
        target_quat: FloatArray,
        target_vel: FloatArray,
        target_angvel: FloatArray,
    ) -> ControlOutput:
        """One control step at the state held in ``data`` (positions up to date): the fused
        step (:mod:`ftcontrol.control.fused`) where it applies, else :meth:`general_step`."""
        if self._fused is not None:
            out = self._fused.step(data, target_pos, target_quat, target_vel, target_angvel)
            if out is not None:
                return out
        return self.general_step(data, target_pos, target_quat, target_vel, target_angvel)

    def general_step(
        self,
        data: mujoco.MjData,
        target_pos: FloatArray,
        target_quat: FloatArray,
        target_vel: FloatArray,
        target_angvel: FloatArray,
    ) -> ControlOutput:
        """One control step for any configuration (the unfused step; the fused one is tested
        equal to it)."""
        kin = self.kinematics
        cfg = self.config
        dt = cfg.dt
        n = kin.n
        idx = self._idx
        quat = self._quat
        mujoco.mju_mat2Quat(quat, data.site_xmat[kin.site_id])
        v, pos_err, ori_err = self.desired_task_velocity(
            data.site_xpos[kin.site_id], quat, target_pos, target_quat, target_vel, target_angvel
        )

        J, ft, terms = self._measures_and_terms(kin.spatial_jacobian(data))
        protect = self._protect

        lb, ub, G_lim, h_lim = combine_constraints([lim.compute_constraint(data, dt) for lim in self.limits], idx.size)

        x: FloatArray | None = None
        slack = False
        if idx.size >= kin.m and ft.rank == kin.m:
            prob = build_control_problem(J, v, lb, ub, terms, dt, G_lim, h_lim)
            if cfg.solver == "osqp":
                x = self._osqp_task.solve(prob)
            elif self._solve is not None:
                x = self._solve(prob)
            else:
                x = solve_control_problem(prob, cfg.solver)
            if x is not None:
                e = J @ x[: idx.size] - v
                if math.sqrt(e @ e) > 1e-6 * (1.0 + math.sqrt(v @ v)):
                    x = None
        if x is None:
            slack = True
            self.slack_solves += 1
            prob = build_slack_problem(J, v, lb, ub, cfg.slack_weight, cfg.damping, G_lim, h_lim)
            if cfg.solver == "osqp":
                x = self._osqp_slack.solve(prob)
            else:
                x = self._solve(prob) if self._solve is not None else solve_control_problem(prob, cfg.solver)
            if x is None and cfg.solver == "osqp":
                x = solve_control_problem(prob, "daqp")
            if x is None:
                x = np.clip(np.zeros(idx.size), lb, ub)
        qdot = np.zeros(n)
        qdot[idx] = x[: idx.size]
        r = np.full(n, np.nan)
        r[idx] = ft.r
        if ft.redundancy == 0 or not self._protect_any:
            min_r = 0.0
        else:
            min_r = float(ft.r.min()) if self._protect_all else float(ft.r[protect].min())
        return ControlOutput(qdot, slack, ft, r, pos_err, ori_err, min_r)
