"""Gradient-ascent strategies: the secondary objective is ``c = -k g`` in the QP's cost, so
the null-space motion is ``k P g`` (``g`` the gradient of the measure, ``P`` the task's
null-space projector), with ``||k g||`` capped at ``secondary_speed`` rad/s."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.strategies.base import Strategy, StrategyContext, StrategyTerms, ascent_terms
from ftcontrol.core.measures import FaultTolerance

__all__ = ["Manipulability", "MinNorm", "RelativeGradient", "RelativeSoftmin", "WeightedSum"]

FloatArray = NDArray[np.float64]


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
        return ascent_terms(ctx, g)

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
        return ascent_terms(ctx, ctx.grad.dr[i])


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
        return ascent_terms(ctx, pi @ ctx.grad.dr[idx])


class WeightedSum(Strategy):
    """Gradient ascent on the weighted sum ``sum_i a_i r_i`` (eq. 10)."""

    name = "weighted-sum"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        return ascent_terms(ctx, ctx.weights @ ctx.grad.dr)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return float(weights @ ft.r)
