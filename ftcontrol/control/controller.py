"""QP resolved-rate controller that spends the redundancy on fault tolerance.

One control step (period ``dt``, seconds) solves, over the velocities ``qdot`` (rad/s) of
the joints the controller believes are working,

    minimise    1/2 ||qdot||^2 + c^T qdot  [- k delta + eps/2 delta^2]  (strategy terms)
    subject to  J qdot = v                                            (task, strict)
                lb <= qdot <= ub                                      (velocity and position limits)
                G qdot <= h                                           (floor avoidance, mink)
                [phi_i + dt g_i . qdot >= phi_min + dt delta  for all i]  (epigraph strategies)

where ``J`` is the scaled task Jacobian of the working joints and ``v = S [v_target + K_p e_p;
omega_target + K_o e_o]`` the desired task velocity (``e_p`` position error in metres,
``e_o`` orientation error as a rotation vector in radians, world frame, ``S`` the task's
row selection and ``1/L`` scaling). Because the task is an equality, any solution is
``J^+ v + (I - J^+ J) z``: the secondary objective moves the arm only in the task's null
space (strict priority).

If that QP is infeasible (a limit, a singularity, too few joints left), the controller
degrades to damped least-squares tracking with the task residual as a penalised slack
``sigma = v - J qdot`` (eliminated analytically):

    minimise  rho/2 ||J qdot - v||^2 + lambda/2 ||qdot||^2   s.t. the same limits,

and if even that fails it returns zero velocity. It never fails to return a command.

Position limits follow mink's ``ConfigurationLimit``: ``gain (q_min - q)/dt <= qdot <=
gain (q_max - q)/dt``; velocity limits ``|qdot_i| <= vmax_i``. Both are box bounds.

Strategies (one class each, one hook :meth:`Strategy.qp_terms`):

======================  ===========================================================
``min-norm``            no secondary objective (minimum-norm velocity)
``manipulability``      gradient ascent on ``log w`` (Yoshikawa; scale-invariant form)
``relative-gradient``   gradient ascent on the active ``min_i r_i``
``relative-softmin``    gradient ascent on ``-1/beta log sum exp(-beta r_i)``
``relative-maximin``    epigraph QP on ``min_i r_i`` (``phi_i = r_i``)
``reduced-maximin``     epigraph QP on ``min_i w_i`` (``phi_i = w_i / w``, w frozen)
``weighted-min``        epigraph QP on ``min_i a_i r_i`` (paper eq. 9)
``weighted-sum``        gradient ascent on ``sum_i a_i r_i`` (paper eq. 10)
``pairwise-maximin``    epigraph QP on ``min_{i<j} r_ij`` (two failures); falls back to
                        ``relative-maximin`` when one degree of redundancy remains
======================  ===========================================================

Gradient strategies add ``c = -k g`` (so the null-space part is ``k P g``); epigraph
strategies maximise ``t = phi_min + dt delta`` over the linearised measures, i.e. the rate
``delta`` (1/s) at which the worst case improves, with the objective ``-k delta``; with a
single active constraint this gives the same step ``k g`` as gradient ascent.
"""

from __future__ import annotations

import math
import types
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import mujoco
import numpy as np
import qpsolvers
from numpy.typing import NDArray

from ftcontrol.errors import InputError
from ftcontrol.core.gradients import GradientLike, LazyGradient
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.core.measures import FaultTolerance, fault_tolerance, worst_case_set

__all__ = [
    "STRATEGIES",
    "ControlOutput",
    "ControlProblem",
    "ControllerConfig",
    "FaultTolerantController",
    "Strategy",
    "StrategyContext",
    "StrategyTerms",
    "build_control_problem",
    "build_slack_problem",
    "make_strategy",
    "pair_gradients",
    "pair_relative_gradients",
    "solve_control_problem",
]

FloatArray = NDArray[np.float64]
SOLVERS: tuple[str, ...] = ("daqp", "osqp")

EPIGRAPH_REGULARIZATION = 1e-2
"""Quadratic weight on the epigraph rate variable (keeps the QP strictly convex)."""

EPIGRAPH_RATE_BOUND = 1e3
"""Bound (1/s) on the epigraph rate variable ``delta``."""


# ---------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ControllerConfig:
    """Controller parameters (all validated at construction).

    Attributes:
        strategy: redundancy-resolution strategy name (see :data:`STRATEGIES`).
        rate: control rate in Hz.
        solver: QP backend: ``daqp`` (default, dense active set, through qpsolvers) or
            ``osqp`` (one :class:`WarmOSQP` solver kept warm across steps: factorisation and
            iterates reused; :func:`solve_control_problem` solves the same problems through
            qpsolvers).
        position_gain: ``K_p`` in 1/s on the position error.
        orientation_gain: ``K_o`` in 1/s on the orientation error.
        gain: ``k``, secondary-objective gain (rad/s per unit gradient).
        secondary_speed: cap (rad/s) on the joint speed the secondary objective asks
            for: gradient strategies scale ``k g`` down to this norm; epigraph strategies
            bound ``t <= min_i phi_i + secondary_speed * dt * ||g_{i*}||`` (``i*`` the active
            worst case), so self-motion stays slow enough for the arm's dynamics to follow.
        softmin_beta: sharpness ``beta`` of the soft-min.
        weights: per-joint weights ``a_i >= 0`` (weighted strategies); None = all 1.
        limit_gain: position-limit gain in (0, 1] (mink's ConfigurationLimit gain).
        slack_weight: ``rho``, the penalty of the task residual in the fallback QP.
        damping: ``lambda``, velocity damping in the fallback QP.
        floor_avoidance: keep the arm's geoms above a geom named ``floor`` (mink
            CollisionAvoidanceLimit) when the model has one.
        floor_margin: minimum distance to the floor (m).
    """

    strategy: str = "relative-maximin"
    rate: float = 100.0
    solver: str = "daqp"
    position_gain: float = 20.0
    orientation_gain: float = 20.0
    gain: float = 5.0
    secondary_speed: float = 0.5
    softmin_beta: float = 20.0
    weights: tuple[float, ...] | None = None
    limit_gain: float = 0.5
    slack_weight: float = 1e4
    damping: float = 1e-3
    floor_avoidance: bool = True
    floor_margin: float = 0.01

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise InputError(f"unknown strategy {self.strategy!r}; valid: {', '.join(STRATEGIES)}", field="strategy")
        if self.solver not in SOLVERS:
            raise InputError(f"unknown solver {self.solver!r}; valid: {', '.join(SOLVERS)}", field="solver")
        for name in ("rate", "position_gain", "orientation_gain", "gain", "secondary_speed", "softmin_beta", "slack_weight", "damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0) or (name in ("rate", "softmin_beta", "slack_weight") and v == 0):
                raise InputError(f"must be a finite number > 0, got {v!r}", field=name)
        if not 0 < self.limit_gain <= 1:
            raise InputError(f"must be in (0, 1], got {self.limit_gain!r}", field="limit_gain")
        if self.weights is not None and any((not math.isfinite(a)) or a < 0 for a in self.weights):
            raise InputError(f"weights must be finite and >= 0, got {list(self.weights)}", field="weights")

    @property
    def dt(self) -> float:
        """Control period in seconds."""
        return 1.0 / self.rate


# ---------------------------------------------------------------------- strategies
class StrategyContext(NamedTuple):
    """What a strategy sees at one control step (over the working joints only).

    Attributes:
        grad: measures and gradients of the working joints' Jacobian.
        dt: control period (s).
        gain: secondary gain ``k``.
        beta: soft-min sharpness.
        weights: ``(n_w,)`` weights of the working joints.
        protect: ``(n_w,)`` bool, the working joints whose failure the strategy guards
            against (all but the structurally intolerant ones, see
            :meth:`ArmKinematics.structurally_intolerant`).
        speed: cap (rad/s) on the secondary objective's joint speed.
        hessian: ``(n_w, m, n_w)`` kinematic Hessian of the working joints' Jacobian (for
            strategies whose measure needs more than the single-joint gradients).
    """

    grad: GradientLike
    dt: float
    gain: float
    beta: float
    weights: FloatArray
    protect: NDArray[np.bool_]
    speed: float = math.inf
    hessian: FloatArray | None = None


class StrategyTerms(NamedTuple):
    """A strategy's contribution to the QP over ``qdot`` (``n_w`` working joints).

    Attributes:
        linear: ``(n_w,)`` linear cost ``c`` (``-k g`` for gradient ascent on ``g``).
        epigraph_phi: ``(r,)`` current values ``phi_i`` for an epigraph (maximin) term, or None.
        epigraph_grad: ``(r, n_w)`` their gradients ``g_i``.
        epigraph_gain: ``k``; the objective gets ``-k delta``.
        epigraph_cap: upper bound of ``t - min_i phi_i = dt delta`` (improvement per step).
    """

    linear: FloatArray
    epigraph_phi: FloatArray | None = None
    epigraph_grad: FloatArray | None = None
    epigraph_gain: float = 0.0
    epigraph_cap: float = math.inf


class Strategy:
    """A redundancy-resolution strategy: one hook, :meth:`qp_terms`.

    Attributes:
        name: the strategy's name.
        uses_gradient: whether it needs the measures' gradients (kinematic Hessian).
    """

    name: ClassVar[str] = "min-norm"
    uses_gradient: ClassVar[bool] = False

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        """The QP terms at this step."""
        return StrategyTerms(np.zeros(ctx.grad.measures.r.size))

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        """The scalar this strategy climbs (for ``initial.mode = "optimize"`` and reports)."""
        return ft.min_r


def _epigraph(ctx: StrategyContext, phi: FloatArray, dphi: FloatArray) -> StrategyTerms:
    n = ctx.grad.measures.r.size
    if phi.size == 0:
        return StrategyTerms(np.zeros(n))
    i = int(np.argmin(phi))
    cap = ctx.speed * ctx.dt * float(np.linalg.norm(dphi[i]))
    return StrategyTerms(np.zeros(n), phi, dphi, ctx.gain, cap)


def _ascent(ctx: StrategyContext, g: FloatArray) -> StrategyTerms:
    """Gradient-ascent terms ``c = -k g``, with ``||k g||`` capped at ``ctx.speed``."""
    step = ctx.gain * g
    norm = float(np.linalg.norm(step))
    if norm > ctx.speed:
        step *= ctx.speed / norm
    return StrategyTerms(-step)


class MinNorm(Strategy):
    """No secondary objective: the minimum-norm velocity that tracks the task."""

    name = "min-norm"


class Manipulability(Strategy):
    """Gradient ascent on ``log w``: ``g_k = tr(J^+ dJ/dq_k)`` (Yoshikawa's measure)."""

    name = "manipulability"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        w = ctx.grad.measures.w
        g = ctx.grad.dw / w if w > 0 else ctx.grad.dw
        return _ascent(ctx, g)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return ft.w


class RelativeGradient(Strategy):
    """Gradient ascent on the active worst case ``r_{i*}``, ``i* = argmin_i r_i``."""

    name = "relative-gradient"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        idx = np.flatnonzero(ctx.protect)
        if idx.size == 0:
            return StrategyTerms(np.zeros(ctx.grad.measures.r.size))
        i = int(idx[np.argmin(ctx.grad.measures.r[idx])])
        return _ascent(ctx, ctx.grad.dr[i])


class RelativeSoftmin(Strategy):
    """Gradient ascent on ``softmin(r) = -1/beta log sum_i exp(-beta r_i)``;
    gradient ``sum_i pi_i grad r_i`` with ``pi = softmax(-beta r)``."""

    name = "relative-softmin"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        idx = np.flatnonzero(ctx.protect)
        if idx.size == 0:
            return StrategyTerms(np.zeros(ctx.grad.measures.r.size))
        r = ctx.grad.measures.r[idx]
        z = -ctx.beta * (r - r.min())
        pi = np.exp(z)
        pi /= pi.sum()
        return _ascent(ctx, pi @ ctx.grad.dr[idx])


class RelativeMaximin(Strategy):
    """Epigraph QP on ``min_i r_i``: ``r_i + dt grad r_i . qdot >= t`` for every protected joint.

    The constraints linearise ``r_i`` itself rather than ``s_i = r_i^2``: ``grad s_i``
    vanishes wherever ``r_i = 0`` (e.g. every in-plane joint of a 7-DOF arm stretched in a
    plane), so an ``s``-epigraph could never leave such a configuration, while the
    subgradient of ``r_i`` (:mod:`ftcontrol.core.gradients`) points out of it.
    """

    name = "relative-maximin"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g, p = ctx.grad, ctx.protect
        return _epigraph(ctx, g.measures.r[p], g.dr[p])


class ReducedMaximin(Strategy):
    """Epigraph QP on ``min_i w_i`` (paper Section V), normalised by the current ``w``:
    ``(w_i + dt grad w_i . qdot) / w >= t``."""

    name = "reduced-maximin"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g, p = ctx.grad, ctx.protect
        w = g.measures.w if g.measures.w > 0 else 1.0
        return _epigraph(ctx, g.measures.w_reduced[p] / w, g.dw_reduced[p] / w)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return ft.min_w_reduced


class WeightedMin(Strategy):
    """Epigraph QP on the weighted worst case ``min_i a_i r_i`` (eq. 9)."""

    name = "weighted-min"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g, p = ctx.grad, ctx.protect
        a = ctx.weights
        return _epigraph(ctx, (a * g.measures.r)[p], (a[:, None] * g.dr)[p])

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return float(np.min(weights * ft.r))


class WeightedSum(Strategy):
    """Gradient ascent on the weighted sum ``sum_i a_i r_i`` (eq. 10)."""

    name = "weighted-sum"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        return _ascent(ctx, ctx.weights @ ctx.grad.dr)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return float(weights @ ft.r)


def pair_gradients(grad: GradientLike, H: FloatArray) -> tuple[FloatArray, FloatArray, list[tuple[int, int]]]:
    """``r_ij^2 = det(P_FF) = P_ii P_jj - P_ij^2`` for every pair ``i < j`` and its gradient.

    Uses ``dP/dq_k = -(A_k + A_k^T)``, ``A_k = J^+ H[k] P``.

    Returns:
        ``(phi, dphi, pairs)`` with ``phi`` ``(npairs,)``, ``dphi`` ``(npairs, n)``.
    """
    P = grad.projector
    n = P.shape[0]
    A = grad.pinv @ H @ P  # (n_k, n, n)
    dP = -(A + A.transpose(0, 2, 1))  # (k, i, j)
    iu, ju = np.triu_indices(n, 1)
    phi = P[iu, iu] * P[ju, ju] - P[iu, ju] ** 2
    dphi = dP[:, iu, iu] * P[ju, ju] + P[iu, iu] * dP[:, ju, ju] - 2 * P[iu, ju] * dP[:, iu, ju]
    return phi, dphi.T.copy(), list(zip(iu.tolist(), ju.tolist()))


def pair_relative_gradients(
    grad: GradientLike, H: FloatArray
) -> tuple[FloatArray, FloatArray, list[tuple[int, int]]]:
    """``r_ij`` for every pair ``i < j`` and its (sub)gradient, for ``n - p >= 2``.

    ``r_ij = sqrt(det(N_F N_F^T)) = sigma_1 sigma_2`` with ``sigma`` the singular values of
    the ``2 x (n-p)`` matrix ``M = [N_i; N_j]`` (Theorem 3). With ``dN/dq_k = -J^+ H[k] V2``
    (rotations of the basis inside the null space leave ``sigma`` unchanged) and
    ``d sigma_a = u_a^T dM v_a``:

        d r_ij / d q_k = sigma_2 u_1^T dM_k v_1 + sigma_1 u_2^T dM_k v_2.

    Where ``r_ij = 0`` (``sigma_2 = 0``, e.g. two in-plane joints of an arm stretched in a
    plane) ``r_ij`` is not differentiable and this is a subgradient pointing out of the
    zero, while the gradient of ``r_ij^2`` (:func:`pair_gradients`) vanishes there.

    Returns:
        ``(r, dr, pairs)`` with ``r`` ``(npairs,)`` and ``dr`` ``(npairs, n)``.
    """
    V2 = grad.measures.null_basis
    n, k = V2.shape
    if k < 2:
        raise ValueError(f"pair gradients need two or more degrees of redundancy, got {k}")
    iu, ju = np.triu_indices(n, 1)
    M = np.stack([V2[iu], V2[ju]], axis=1)  # (npairs, 2, k)
    U, sv, Vt = np.linalg.svd(M, full_matrices=False)  # U (p,2,2), sv (p,2), Vt (p,2,k)
    D = -(grad.pinv @ H @ V2)  # (n_k, n, k) = dN/dq_k
    Di, Dj = D[:, iu, :], D[:, ju, :]  # (n_k, npairs, k)

    def bilinear(a: int) -> FloatArray:
        v = Vt[:, a, :]  # (npairs, k)
        return U[:, 0, a] * (Di * v).sum(axis=2) + U[:, 1, a] * (Dj * v).sum(axis=2)  # (n_k, npairs)

    dr = sv[:, 1] * bilinear(0) + sv[:, 0] * bilinear(1)  # (n_k, npairs)
    # At sigma_2 = 0 with k > 2 the right singular vector v_2 is any unit vector orthogonal
    # to v_1, and r_ij grows like sigma_1 ||B dq|| with B = u_2^T dM (I - v_1 v_1^T): use
    # the steepest-ascent direction of that norm.
    for p in np.flatnonzero((sv[:, 1] <= 1e-9 * sv[:, 0]) & (sv[:, 0] > 0)):
        u2 = U[p, :, 1]
        v1 = Vt[p, 0, :]
        B = u2[0] * Di[:, p, :] + u2[1] * Dj[:, p, :]  # (n_k, k)
        B = B - np.outer(B @ v1, v1)
        _, _, wt = np.linalg.svd(B, full_matrices=False)
        d = B @ wt[0]
        dr[:, p] = sv[p, 0] * d
    return sv[:, 0] * sv[:, 1], dr.T.copy(), list(zip(iu.tolist(), ju.tolist()))


class PairwiseMaximin(Strategy):
    """Epigraph QP on the worst two-joint relative manipulability ``min_{i<j} r_ij``
    (linearised with :func:`pair_relative_gradients`); with one degree of redundancy left
    it protects against the next single failure (``relative-maximin``)."""

    name = "pairwise-maximin"
    uses_gradient = True
    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g = ctx.grad
        if g.measures.redundancy < 2:
            return RelativeMaximin().qp_terms(ctx)
        if ctx.hessian is None:
            raise ValueError("pairwise-maximin needs StrategyContext.hessian")
        phi, dphi, pairs = pair_relative_gradients(g, ctx.hessian)
        keep = np.asarray([bool(ctx.protect[i] and ctx.protect[j]) for i, j in pairs])
        return _epigraph(ctx, phi[keep], dphi[keep])

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        if ft.redundancy < 2:
            return ft.min_r
        return worst_case_set(ft, 2).r


STRATEGY_CLASSES: dict[str, type[Strategy]] = {
    c.name: c
    for c in (
        MinNorm,
        Manipulability,
        RelativeGradient,
        RelativeSoftmin,
        RelativeMaximin,
        ReducedMaximin,
        WeightedMin,
        WeightedSum,
        PairwiseMaximin,
    )
}
STRATEGIES: tuple[str, ...] = tuple(STRATEGY_CLASSES)
"""Names of all strategies, in a stable order."""


def make_strategy(name: str) -> Strategy:
    """Instantiate a strategy by name.

    Raises:
        InputError: unknown name (the message lists the valid names).
    """
    try:
        return STRATEGY_CLASSES[name]()
    except KeyError:
        raise InputError(f"unknown strategy {name!r}; valid: {', '.join(STRATEGIES)}", field="strategy") from None


# ---------------------------------------------------------------------- QP build / solve
class ControlProblem(NamedTuple):
    """An inspectable QP ``min 1/2 x^T P x + q^T x  s.t.  G x <= h, A x = b, lb <= x <= ub``.

    The first ``n_qdot`` variables are the working joints' velocities; an epigraph
    problem has one more variable ``delta``, the improvement rate of the worst case (1/s).

    Attributes:
        kind: ``"task"`` (strict task equality) or ``"slack"`` (least-squares fallback).
    """

    P: FloatArray
    q: FloatArray
    G: FloatArray | None
    h: FloatArray | None
    A: FloatArray | None
    b: FloatArray | None
    lb: FloatArray
    ub: FloatArray
    n_qdot: int
    kind: str

    def as_qpsolvers(self) -> qpsolvers.Problem:
        """The same problem as a :class:`qpsolvers.Problem`."""
        return qpsolvers.Problem(self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub)


def _stack_ineq(G_lim: FloatArray | None, h_lim: FloatArray | None) -> tuple[FloatArray | None, FloatArray | None]:
    """Extra inequalities, or (None, None) when there are none."""
    if G_lim is None or G_lim.shape[0] == 0:
        return None, None
    return G_lim, h_lim


def build_control_problem(
    J: FloatArray,
    v: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    terms: StrategyTerms,
    dt: float,
    G_lim: FloatArray | None = None,
    h_lim: FloatArray | None = None,
) -> ControlProblem:
    """Build the strict-priority QP of the module docstring (pure function).

    Args:
        J: ``(m, n_w)`` task Jacobian of the working joints.
        v: ``(m,)`` desired task velocity.
        lb, ub: ``(n_w,)`` velocity bounds (rad/s).
        terms: the strategy's terms.
        dt: control period (s).
        G_lim, h_lim: extra inequalities ``G qdot <= h`` (e.g. floor avoidance).
    """
    m, n = J.shape
    if terms.epigraph_phi is None:
        P = np.eye(n)
        G, h = _stack_ineq(G_lim, h_lim)
        return ControlProblem(P, terms.linear.copy(), G, h, J, v, lb, ub, n, "task")
    phi, gphi = terms.epigraph_phi, terms.epigraph_grad
    assert gphi is not None
    # Epigraph in rate form: t = phi_min + dt * delta, delta the worst case's improvement
    # rate (1/s). phi_i + dt g_i . qdot >= t  <=>  -g_i . qdot + delta <= (phi_i - phi_min)/dt,
    # and -(k/dt) t = const - k delta. This keeps every entry O(1) (well scaled for OSQP too).
    phi_min = float(phi.min())
    r = phi.size
    n1 = n + 1
    P = np.eye(n1)
    P[n, n] = EPIGRAPH_REGULARIZATION
    q = np.empty(n1)
    q[:n] = terms.linear
    q[n] = -terms.epigraph_gain
    n_lim = 0 if G_lim is None else G_lim.shape[0]
    G = np.zeros((r + n_lim, n1))
    h = np.empty(r + n_lim)
    np.negative(gphi, out=G[:r, :n])
    G[:r, n] = 1.0
    np.subtract(phi, phi_min, out=h[:r])
    h[:r] /= dt
    if n_lim:
        assert G_lim is not None and h_lim is not None
        G[r:, :n] = G_lim
        h[r:] = h_lim
    A = np.zeros((m, n1))
    A[:, :n] = J
    d_hi = terms.epigraph_cap / dt if math.isfinite(terms.epigraph_cap) else EPIGRAPH_RATE_BOUND
    lb1 = np.empty(n1)
    lb1[:n] = lb
    lb1[n] = -EPIGRAPH_RATE_BOUND
    ub1 = np.empty(n1)
    ub1[:n] = ub
    ub1[n] = min(d_hi, EPIGRAPH_RATE_BOUND)
    return ControlProblem(P, q, G, h, A, v, lb1, ub1, n, "task")


def build_slack_problem(
    J: FloatArray,
    v: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    rho: float,
    damping: float,
    G_lim: FloatArray | None = None,
    h_lim: FloatArray | None = None,
) -> ControlProblem:
    """Least-squares fallback: ``min rho/2 ||J qdot - v||^2 + damping/2 ||qdot||^2`` under
    the limits (the task residual is the eliminated, penalised slack)."""
    n = J.shape[1]
    P = rho * (J.T @ J) + damping * np.eye(n)
    q = -rho * (J.T @ v)
    G, h = _stack_ineq(G_lim, h_lim)
    return ControlProblem(P, q, G, h, None, None, lb, ub, n, "slack")


def solve_control_problem(
    problem: ControlProblem, solver: str = "daqp", initvals: FloatArray | None = None
) -> FloatArray | None:
    """Solve with qpsolvers; returns ``x`` or None when the solver found no solution."""
    kwargs: dict[str, Any] = {}
    qp = problem.as_qpsolvers()
    if solver == "osqp":
        kwargs = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 8000}
        from scipy import sparse

        qp = qpsolvers.Problem(
            sparse.csc_matrix(problem.P), problem.q,
            None if problem.G is None else sparse.csc_matrix(problem.G), problem.h,
            None if problem.A is None else sparse.csc_matrix(problem.A), problem.b, problem.lb, problem.ub,
        )
    try:
        if solver == "osqp":
            with warnings.catch_warnings():
                # osqp >= 1.0 warns that solve()'s raise_error default will change; qpsolvers
                # checks the status itself
                warnings.filterwarnings("ignore", message="The default value of raise_error", category=PendingDeprecationWarning)
                sol = qpsolvers.solve_problem(qp, solver=solver, initvals=initvals, **kwargs)
        else:
            sol = qpsolvers.solve_problem(qp, solver=solver, initvals=initvals, **kwargs)
    except Exception:  # solver-side failure counts as "no solution"
        return None
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None
    return np.asarray(sol.x, dtype=np.float64)


class WarmOSQP:
    """OSQP kept warm across control steps: one solver object whose factorisation and
    last primal/dual iterates are reused while the problem's shape stays the same.

    The QP is passed to OSQP as ``min 1/2 x^T P x + q^T x  s.t.  l <= C x <= u`` with
    ``C = [A; G; I]``, stored with a dense sparsity pattern so that every step is an
    ``update`` of the values (``Px``, ``Ax``, ``q``, ``l``, ``u``), not a new ``setup``.
    """

    SETTINGS: ClassVar[dict[str, object]] = {
        "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 8000, "verbose": False,
    }

    def __init__(self) -> None:
        self._key: tuple[int, int] | None = None
        self._solver: Any = None
        self.setups = 0

    @staticmethod
    def _stack(problem: ControlProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = problem.P.shape[0]
        blocks: list[FloatArray] = []
        lo: list[FloatArray] = []
        hi: list[FloatArray] = []
        if problem.A is not None and problem.b is not None:
            blocks.append(problem.A)
            lo.append(problem.b)
            hi.append(problem.b)
        if problem.G is not None and problem.h is not None:
            blocks.append(problem.G)
            lo.append(np.full(problem.G.shape[0], -np.inf))
            hi.append(problem.h)
        blocks.append(np.eye(n))
        lo.append(problem.lb)
        hi.append(problem.ub)
        return np.vstack(blocks), np.concatenate(lo), np.concatenate(hi)

    def solve(self, problem: ControlProblem) -> FloatArray | None:
        """Solve ``problem`` warm-started from the previous one; None if not solved."""
        import osqp
        from scipy import sparse

        C, lo, hi = self._stack(problem)
        n = problem.P.shape[0]
        key = (n, C.shape[0])
        rows, cols = self._triu_cm(n)
        Px = problem.P[rows, cols]
        Ax = C.T.ravel()  # column-major values of the dense pattern
        if key != self._key:
            Pc = sparse.csc_matrix((Px, rows, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])), shape=(n, n))
            r = C.shape[0]
            Ac = sparse.csc_matrix((Ax, np.tile(np.arange(r), n), np.arange(0, r * n + 1, r)), shape=(r, n))
            solver = osqp.OSQP()
            solver.setup(Pc, problem.q, Ac, lo, hi, **self.SETTINGS)
            self._solver, self._key = solver, key
            self.setups += 1
        else:
            assert self._solver is not None
            self._solver.update(q=problem.q, l=lo, u=hi, Px=Px, Ax=Ax)
        res = self._solver.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or res.x is None or not np.all(np.isfinite(res.x)):
            self._key = None  # start afresh next time
            return None
        return np.asarray(res.x, dtype=np.float64)

    _triu_cache: ClassVar[dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]]] = {}

    @classmethod
    def _triu_cm(cls, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Row and column indices of the upper triangle in column-major (CSC) order."""
        if n not in cls._triu_cache:
            cols, rows = np.tril_indices(n)  # (col, row) pairs with row <= col, column by column
            cls._triu_cache[n] = (rows, cols)
        return cls._triu_cache[n]


# ---------------------------------------------------------------------- the controller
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
    """

    kinematics: ArmKinematics
    config: ControllerConfig
    velocity_limits: FloatArray
    working: NDArray[np.bool_] = field(init=False)
    slack_solves: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        kin = self.kinematics
        n = kin.n
        self.velocity_limits = np.asarray(self.velocity_limits, dtype=np.float64).reshape(-1)
        if self.velocity_limits.shape != (n,) or np.any(self.velocity_limits <= 0):
            raise InputError(f"need {n} positive velocity limits, got {self.velocity_limits.tolist()}", field="velocity_limits")
        self.working = np.ones(n, dtype=bool)
        self.strategy = make_strategy(self.config.strategy)
        w = self.config.weights
        if w is not None and len(w) != n:
            raise InputError(f"needs {n} weights (one per joint: {', '.join(kin.joint_names)}), got {len(w)}", field="weights")
        self.weights = np.ones(n) if w is None else np.asarray(w, dtype=np.float64)
        self._rows = np.asarray(kin.task.rows)
        self._row_scale = kin._row_scale
        self._lin = np.asarray(kin.task.linear_rows)
        self._ang = np.asarray(kin.task.angular_rows)
        self._floor = self._make_floor_limit()
        self._v6 = np.zeros(6)
        self._structural_cache: dict[bytes, tuple[int, ...]] = {}
        self._update_sets()

    def _update_sets(self) -> None:
        """Recompute the working indices, the structural set and the protect mask."""
        self._idx = np.flatnonzero(self.working)
        self.structural: tuple[int, ...] = self._structural()
        self._protect = ~np.isin(self._idx, self.structural)
        self._protect_all = bool(self._protect.all())
        self._protect_any = bool(self._protect.any())
        self._dofs_w = self.kinematics.dof_ids[self._idx]
        self._qpos_w = self.kinematics.qpos_ids[self._idx]
        self._full = bool(self._idx.size == self.kinematics.n)
        rng = self.kinematics.range[self._idx]
        big = 1e9  # unlimited joints: (lo - q) g is clipped to the speed limit anyway
        self._lo_w = np.where(np.isfinite(rng[:, 0]), rng[:, 0], -big)
        self._hi_w = np.where(np.isfinite(rng[:, 1]), rng[:, 1], big)
        self._vmax_w = self.velocity_limits[self._idx]
        self._weights_w = self.weights[self._idx]
        self._quat = np.empty(4)
        self._ns = types.SimpleNamespace(data=None)
        self._osqp_task = WarmOSQP()
        self._osqp_slack = WarmOSQP()

    def _structural(self) -> tuple[int, ...]:
        key = self.working.tobytes()
        if key not in self._structural_cache:
            self._structural_cache[key] = self.kinematics.structurally_intolerant(self.working)
        return self._structural_cache[key]

    # ------------------------------------------------------------------ setup
    def _make_floor_limit(self) -> Any:
        model = self.kinematics.model
        if not self.config.floor_avoidance:
            return None
        fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        if fid < 0:
            return None
        import mink

        # arm geoms: geoms on bodies moved by the arm joints that can collide
        arm_bodies = set()
        for j in self.kinematics.joint_ids:
            arm_bodies.add(int(model.jnt_bodyid[j]))
        moved = set()
        for b in range(model.nbody):
            a = b
            while a > 0:
                if a in arm_bodies:
                    moved.add(b)
                    break
                a = int(model.body_parentid[a])
        geoms = [
            g
            for g in range(model.ngeom)
            if int(model.geom_bodyid[g]) in moved and (model.geom_contype[g] or model.geom_conaffinity[g])
        ]
        # skip geoms on the first moving body (they sit on the floor by design)
        first = int(model.jnt_bodyid[self.kinematics.joint_ids[0]])
        geoms = [g for g in geoms if int(model.geom_bodyid[g]) != first]
        if not geoms:
            return None
        self._floor_geoms = np.asarray(geoms)
        self._floor_id = fid
        limit = mink.CollisionAvoidanceLimit(
            model,
            geom_pairs=[(geoms, [fid])],
            minimum_distance_from_collisions=self.config.floor_margin,
            collision_detection_distance=max(0.1, 5 * self.config.floor_margin),
            gain=0.85,
        )
        return limit

    def _near_floor(self, data: mujoco.MjData) -> bool:
        """Cheap pre-test: can any arm geom's bounding sphere be within the detection
        distance of the floor plane (``z = floor height``)? Only then ask mink."""
        z = data.geom_xpos[self._floor_geoms, 2] - self.kinematics.model.geom_rbound[self._floor_geoms]
        floor_z = float(data.geom_xpos[self._floor_id, 2])
        return bool(np.min(z) - floor_z < self._floor.collision_detection_distance)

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
        v = v6[self.kinematics._row_sel] * self._row_scale
        ori = math.sqrt(e_o @ e_o) if self.kinematics.task.has_orientation else float("nan")
        return v, math.sqrt(e_p @ e_p), ori

    def step(
        self,
        data: mujoco.MjData,
        target_pos: FloatArray,
        target_quat: FloatArray,
        target_vel: FloatArray,
        target_angvel: FloatArray,
    ) -> ControlOutput:
        """One control step at the state held in ``data`` (positions up to date)."""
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

        J6 = kin.spatial_jacobian(data)
        J_all = J6[kin._row_sel] * kin._row_scale_j
        J = J_all if self._full else J_all[:, idx]
        strat = self.strategy
        grad: GradientLike | None = None
        protect = self._protect
        if strat.uses_gradient and idx.size > kin.m:
            H_all = kin.task_hessian(J6)
            H = H_all if self._full else H_all[idx][:, :, idx]
            grad = LazyGradient(J, H)
            ctx = StrategyContext(grad, dt, cfg.gain, cfg.softmin_beta, self._weights_w, protect, cfg.secondary_speed, H)
            terms = strat.qp_terms(ctx)
            ft = grad.measures
        else:
            ft = fault_tolerance(J)
            terms = StrategyTerms(np.zeros(idx.size))

        q = data.qpos[self._qpos_w]
        vmax = self._vmax_w
        g = cfg.limit_gain / dt
        # mink ConfigurationLimit as box bounds, clipped to the speed limits; outside the
        # range both bounds point back inside (unlimited joints: the speed limit alone).
        lb = self._lo_w - q
        lb *= g
        np.clip(lb, -vmax, vmax, out=lb)
        ub = self._hi_w - q
        ub *= g
        np.clip(ub, -vmax, vmax, out=ub)

        G_lim = h_lim = None
        if self._floor is not None and self._near_floor(data):
            self._ns.data = data
            cons = self._floor.compute_qp_inequalities(self._ns, dt)
            if cfg.solver == "osqp":  # constant shape keeps the warm solver's factorisation
                G_lim = cons.G[:, self._dofs_w]
                h_lim = np.minimum(cons.h, 1e30)
            else:
                active = cons.h < np.inf
                if active.any():
                    G_lim = cons.G[active][:, self._dofs_w]
                    h_lim = cons.h[active]

        x: FloatArray | None = None
        slack = False
        if idx.size >= kin.m and ft.rank == kin.m:
            prob = build_control_problem(J, v, lb, ub, terms, dt, G_lim, h_lim)
            if cfg.solver == "osqp":
                x = self._osqp_task.solve(prob)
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
            x = self._osqp_slack.solve(prob) if cfg.solver == "osqp" else solve_control_problem(prob, cfg.solver)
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
