"""The strategy hook: what a strategy sees (:class:`StrategyContext`) and what it gives
(:class:`StrategyTerms`), the :class:`Strategy` base class, and the two shapes of terms every
built-in strategy uses: gradient ascent (:func:`ascent_terms`) and an epigraph
(:func:`epigraph_terms`)."""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.gradients import GradientLike
from ftcontrol.core.measures import FaultTolerance

__all__ = ["Strategy", "StrategyContext", "StrategyTerms", "ascent_terms", "epigraph_terms"]

FloatArray = NDArray[np.float64]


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
        min_redundancy: the degree of redundancy ``n - m`` an arm needs for this strategy
            to apply (checked by :func:`ftcontrol.control.strategies.check_strategy`).
    """

    name: ClassVar[str] = "min-norm"
    uses_gradient: ClassVar[bool] = False
    min_redundancy: ClassVar[int] = 0

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        """The QP terms at this step."""
        return StrategyTerms(np.zeros(ctx.grad.measures.r.size))

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        """The scalar this strategy climbs (for ``initial.mode = "optimize"`` and reports)."""
        return ft.min_r


def epigraph_terms(ctx: StrategyContext, phi: FloatArray, dphi: FloatArray) -> StrategyTerms:
    """Epigraph (maximin) terms over the measures ``phi`` ``(r,)`` with gradients ``dphi``
    ``(r, n_w)``; the improvement per step is capped at ``speed * dt * ||dphi_{i*}||``
    (``i*`` the current worst case). No measure: no secondary objective."""
    n = ctx.grad.measures.r.size
    if phi.size == 0:
        return StrategyTerms(np.zeros(n))
    i = int(np.argmin(phi))
    cap = ctx.speed * ctx.dt * float(np.linalg.norm(dphi[i]))
    return StrategyTerms(np.zeros(n), phi, dphi, ctx.gain, cap)


def ascent_terms(ctx: StrategyContext, g: FloatArray) -> StrategyTerms:
    """Gradient-ascent terms ``c = -k g``, with ``||k g||`` capped at ``ctx.speed``."""
    step = ctx.gain * g
    norm = float(np.linalg.norm(step))
    if norm > ctx.speed:
        step *= ctx.speed / norm
    return StrategyTerms(-step)
