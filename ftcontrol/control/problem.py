"""The control step's QP as an inspectable problem: pure ``build_*`` functions that return a
:class:`ControlProblem`, separate from the ``solve_*`` functions (:mod:`ftcontrol.control.solvers`).

Over the velocities ``qdot`` (rad/s) of the working joints, with period ``dt`` (s)::

    minimise    1/2 ||qdot||^2 + c^T qdot  [- k delta + eps/2 delta^2]  (strategy terms)
    subject to  J qdot = v                                            (task, strict)
                lb <= qdot <= ub                                      (box limits)
                G qdot <= h                                           (other limits)
                [phi_i + dt g_i . qdot >= phi_min + dt delta  for all i]  (epigraph strategies)

Because the task is an equality, any solution is ``J^+ v + (I - J^+ J) z``: the secondary
objective moves the arm only in the task's null space (strict priority). The fallback
(:func:`build_slack_problem`) is damped least squares with the task residual as a penalised,
eliminated slack.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from ftcontrol.control.strategies import StrategyTerms

__all__ = ["EPIGRAPH_RATE_BOUND", "EPIGRAPH_REGULARIZATION", "ControlProblem", "build_control_problem", "build_slack_problem"]

FloatArray = NDArray[np.float64]

EPIGRAPH_REGULARIZATION = 1e-2
"""Quadratic weight on the epigraph rate variable (keeps the QP strictly convex)."""

EPIGRAPH_RATE_BOUND = 1e3
"""Bound (1/s) on the epigraph rate variable ``delta``."""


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
