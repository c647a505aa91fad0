"""``ft-plan``: track a failure-tolerant nominal motion planned over the whole path, then
recover with a secondary objective (issue 25; the planner is :mod:`ftcontrol.planning.planner`).

Before the path starts the simulation plans the nominal ``q*(t)``
(:func:`~ftcontrol.planning.planner.plan_motion`: the motion on the path that survives the
most single locks, by the reachability oracle) and binds it to the objective
(:meth:`PlannedNominal.bind`). Until the controller knows of a failure, the objective is a
hook with the linear term

    c = -(qdot*(t) + k (q*(t) - q))        (rad/s; over the working joints)

so that the QP ``min 1/2 ||qdot||^2 + c . qdot`` s.t. ``J qdot = v`` gives
``qdot = J^+ v + P (qdot*(t) + k (q*(t) - q))``, ``P = I - J^+ J``: the task as always, and in
the null space the plan's velocity plus a pull ``k`` (``[controller].gain``, 1/s) onto it.
Once a failure is known, the step plan of the new working set holds the secondary's own term
(:meth:`PlannedNominal.term_for`; ``relative-maximin`` by default, or ``ft_secondary`` when
the scenario sets it), run by either back-end like the secondary on its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.strategies.base import Hook, Strategy, StrategyTerms, Term
from ftcontrol.core.measures import FaultTolerance

if TYPE_CHECKING:
    from ftcontrol.control.state import ControlState

__all__ = ["DEFAULT_SECONDARY", "NominalAt", "PlannedNominal"]

FloatArray = NDArray[np.float64]

NominalAt = Callable[[float], tuple[FloatArray, FloatArray]]
"""``at(t) -> (q*(t), qdot*(t))``: the planned motion (``(n,)`` rad) and velocity (rad/s)
at time ``t`` (s), over all the arm's joints."""

DEFAULT_SECONDARY = "relative-maximin"
"""The objective ``ft-plan`` recovers with unless ``[controller].ft_secondary`` is set."""


class PlannedNominal(Strategy):
    """Track a planned failure-tolerant nominal motion; after a failure, the secondary objective."""

    name = "ft-plan"

    def __init__(self, secondary: Strategy) -> None:
        self.secondary = secondary
        self._at: NominalAt | None = None

    def bind(self, at: NominalAt) -> None:
        """Give the objective its planned motion (the simulation does, before the run; an
        objective with none bound acts as its secondary, as in a start search)."""
        self._at = at

    @property
    def bound(self) -> bool:
        """Whether a planned motion is bound."""
        return self._at is not None

    def term(self) -> Term:
        return Hook()

    def term_for(self, failed: tuple[int, ...]) -> Term:
        """The plan's hook while no failure is known, then the secondary's term."""
        return Hook() if not failed else self.secondary.term_for(failed)

    def qp_terms(self, state: ControlState) -> StrategyTerms:
        if state.failed or self._at is None:  # unbound (a start search before any plan): the secondary
            return self.secondary.qp_terms(state)
        q_star, v_star = self._at(state.time)
        idx = state.working
        return StrategyTerms(-(v_star[idx] + state.gain * (q_star[idx] - state.q)))

    def measure(self, ft: FaultTolerance, weights: FloatArray) -> float:
        return self.secondary.measure(ft, weights)
