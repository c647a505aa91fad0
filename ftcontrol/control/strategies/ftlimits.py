"""``ft-limits``: artificial joint limits that guarantee the task after any single lock
(Roberts, Jamisola and Maciejewski 2007; Hoover et al. 2015; Bader and Maciejewski 2020).

Before the path starts, the simulation computes a certificate
(:func:`ftcontrol.sim.ft_limits.certify_limits`): per joint a range such that a lock of any
joint anywhere in its range, at any point of the path, leaves the other joints able to
follow the rest of the path within their real limits. Until the first failure the
controller enforces these ranges as box limits
(:class:`~ftcontrol.control.limits.ArtificialLimit`); after it, the real limits. This class
is only the secondary objective that runs inside those limits: the strategy named by
``[controller].ft_secondary`` (``min-norm`` by default), whose QP terms it passes on.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.strategies.base import Strategy, StrategyContext, StrategyTerms
from ftcontrol.core.measures import FaultTolerance

__all__ = ["FTLimits"]

FloatArray = NDArray[np.float64]


class FTLimits(Strategy):
    """Certified artificial joint limits until the first failure, inside them a secondary objective (min-norm by default)."""

    name = "ft-limits"
    uses_artificial_limits: ClassVar[bool] = True

    def __init__(self, secondary: Strategy | None = None) -> None:
        if secondary is not None and isinstance(secondary, FTLimits):
            raise ValueError("ft-limits cannot be its own secondary objective")
        self.secondary = secondary if secondary is not None else Strategy()
        self.uses_gradient = self.secondary.uses_gradient  # type: ignore[misc]

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        """The secondary objective's terms."""
        return self.secondary.qp_terms(ctx)

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        """The secondary objective's measure."""
        return self.secondary.measure(ft, weights)
