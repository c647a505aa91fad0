"""The objective hook: what a strategy gives (:class:`StrategyTerms`) at a
:class:`~ftcontrol.control.state.ControlState`, the :class:`Strategy` base class, the two
shapes of terms (gradient ascent, :func:`ascent_terms`; an epigraph, :func:`epigraph_terms`),
and what a strategy declares to the step plan (:class:`Term`).

A strategy's hook :meth:`Strategy.qp_terms` is called at every control step. Reading
``state.grad`` or ``state.hessian`` is what computes the gradients: there is no flag to set.
Its terms shape the motion wherever the working joints have a null space (``n_w > m``;
without one the task alone fixes the velocity, and the QP holds no secondary term).

The shipped strategies also *declare* their term (:meth:`Strategy.term`): no term, gradient
ascent on a named quantity, or an epigraph over a named family of measures. The step plan
(:mod:`ftcontrol.control.plan`) is compiled from these declarations; both back-ends
evaluate the named quantities (the numpy reference in :mod:`ftcontrol.control.strategies.reference`,
the compiled one in :mod:`ftcontrol.control.backend`). A strategy that declares nothing
(the default, :class:`Hook`) is run through its hook on either back-end.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.measures import FaultTolerance

if TYPE_CHECKING:
    from ftcontrol.control.limits import Limit, LimitContext
    from ftcontrol.control.state import ControlState

__all__ = [
    "ASCENT_QUANTITIES",
    "EPIGRAPH_QUANTITIES",
    "Ascent",
    "Epigraph",
    "Hook",
    "NoTerm",
    "Strategy",
    "StrategySetup",
    "StrategyTerms",
    "Term",
    "ascent_terms",
    "epigraph_terms",
]

FloatArray = NDArray[np.float64]

AscentQuantity = Literal["log-w", "min-r", "softmin-r", "weighted-sum-r"]
EpigraphQuantity = Literal["r", "weighted-r", "reduced-w", "pair-r"]

ASCENT_QUANTITIES: tuple[str, ...] = ("log-w", "min-r", "softmin-r", "weighted-sum-r")
"""Quantities an :class:`Ascent` term may climb (gradient ``g`` over the working joints):
``log-w`` ``dw / w``; ``min-r`` ``dr_{i*}``, ``i* = argmin_{i protected} r_i``; ``softmin-r``
``sum_i pi_i dr_i`` with ``pi = softmax(-beta r)`` over the protected joints;
``weighted-sum-r`` ``sum_i a_i dr_i``."""

EPIGRAPH_QUANTITIES: tuple[str, ...] = ("r", "weighted-r", "reduced-w", "pair-r")
"""Families ``phi_i`` an :class:`Epigraph` term may maximise the minimum of (over the protected
joints): ``r`` ``r_i``; ``weighted-r`` ``a_i r_i``; ``reduced-w`` ``w_i / w`` (``w`` frozen);
``pair-r`` ``r_ij`` over protected pairs (``r`` once fewer than two degrees of redundancy
are left)."""


@dataclass(frozen=True)
class NoTerm:
    """No secondary objective (the minimum-norm velocity)."""


@dataclass(frozen=True)
class Ascent:
    """Gradient ascent ``c = -k g`` on a named quantity (:data:`ASCENT_QUANTITIES`), with
    ``||k g||`` capped at the secondary speed."""

    quantity: AscentQuantity


@dataclass(frozen=True)
class Epigraph:
    """An epigraph term over a named family ``phi_i`` (:data:`EPIGRAPH_QUANTITIES`) and its
    gradients (see :func:`~ftcontrol.control.problem.build_control_problem`)."""

    quantity: EpigraphQuantity


@dataclass(frozen=True)
class Hook:
    """The strategy's own :meth:`Strategy.qp_terms`, called at every step."""


Term = NoTerm | Ascent | Epigraph | Hook
"""What a strategy declares to the step plan."""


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
    """A redundancy-resolution strategy (an objective): one hook, :meth:`qp_terms`.

    A user strategy subclasses this, sets :attr:`name` and overrides :meth:`qp_terms`; it
    reads whatever it needs from the state (``state.grad.dr``, ``state.hessian``, ...), and
    reading is what computes it. :func:`~ftcontrol.control.strategies.register_strategy`
    makes it usable by name in scenarios and on the command line.

    Attributes:
        name: the strategy's name.
        min_redundancy: the degree of redundancy ``n - m`` an arm needs for this strategy
            to apply (checked by :func:`ftcontrol.control.strategies.check_strategy`).
    """

    name: ClassVar[str] = ""
    min_redundancy: ClassVar[int] = 0

    def term(self) -> Term:
        """What the step plan holds for this strategy: :class:`Hook` (call :meth:`qp_terms`
        at every step) unless a subclass declares a named term."""
        return Hook()

    def term_for(self, failed: tuple[int, ...]) -> Term:
        """What the step plan of a working set holds, ``failed`` the joints known to be locked
        (:meth:`term` whatever they are, unless a strategy changes its term at a failure)."""
        return self.term()

    def qp_terms(self, state: ControlState) -> StrategyTerms:
        """The QP terms at this step (no term by default)."""
        return StrategyTerms(np.zeros(state.n))

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        """The scalar this strategy climbs (for ``initial.mode = "optimize"`` and reports)."""
        return ft.min_r


class StrategySetup(NamedTuple):
    """What a registered strategy puts into a controller.

    Attributes:
        objective: the objective whose terms the QP gets.
        limits: factories of the limits it brings (each called with a
            :class:`~ftcontrol.control.limits.LimitContext`).
    """

    objective: Strategy
    limits: tuple[Callable[[LimitContext], Limit], ...] = ()


def epigraph_terms(state: ControlState, phi: FloatArray, dphi: FloatArray) -> StrategyTerms:
    """Epigraph (maximin) terms over the measures ``phi`` ``(r,)`` with gradients ``dphi``
    ``(r, n_w)``; the improvement per step is capped at ``speed * dt * ||dphi_{i*}||``
    (``i*`` the current worst case). No measure: no secondary objective."""
    n = state.n
    if phi.size == 0:
        return StrategyTerms(np.zeros(n))
    i = int(np.argmin(phi))
    cap = state.speed * state.dt * float(np.linalg.norm(dphi[i]))
    return StrategyTerms(np.zeros(n), phi, dphi, state.gain, cap)


def ascent_terms(state: ControlState, g: FloatArray) -> StrategyTerms:
    """Gradient-ascent terms ``c = -k g``, with ``||k g||`` capped at ``state.speed``."""
    step = state.gain * g
    norm = float(np.linalg.norm(step))
    if norm > state.speed:
        step *= state.speed / norm
    return StrategyTerms(-step)
