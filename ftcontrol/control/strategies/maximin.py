"""Epigraph (maximin) strategies: maximise the rate ``delta`` (1/s) at which the worst of
the linearised measures ``phi_i + dt g_i . qdot`` improves (see
:func:`ftcontrol.control.problem.build_control_problem`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.strategies.base import Strategy, StrategyContext, StrategyTerms, epigraph_terms
from ftcontrol.core.measures import FaultTolerance

__all__ = ["ReducedMaximin", "RelativeMaximin", "WeightedMin"]

FloatArray = NDArray[np.float64]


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
        return epigraph_terms(ctx, g.measures.r[p], g.dr[p])


class ReducedMaximin(Strategy):
    """Epigraph QP on ``min_i w_i`` (paper Section V), normalised by the current ``w``:
    ``(w_i + dt grad w_i . qdot) / w >= t``."""

    name = "reduced-maximin"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g, p = ctx.grad, ctx.protect
        w = g.measures.w if g.measures.w > 0 else 1.0
        return epigraph_terms(ctx, g.measures.w_reduced[p] / w, g.dw_reduced[p] / w)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return ft.min_w_reduced


class WeightedMin(Strategy):
    """Epigraph QP on the weighted worst case ``min_i a_i r_i`` (eq. 9)."""

    name = "weighted-min"
    uses_gradient = True

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        g, p = ctx.grad, ctx.protect
        a = ctx.weights
        return epigraph_terms(ctx, (a * g.measures.r)[p], (a[:, None] * g.dr)[p])

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return float(np.min(weights * ft.r))
