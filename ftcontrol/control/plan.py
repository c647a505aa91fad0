"""The step plan: compiled once per working set from what the objectives and the limits
declare, and run at every control step by a back-end (the numpy reference,
:mod:`ftcontrol.control.reference`, or the compiled one, :mod:`ftcontrol.control.compiled`).

:func:`build_step_plan` is a pure function of the objectives, the limits (told the working
joints already) and the working set; the :class:`StepPlan` it returns says, inspectably:

* which terms the QP gets: per objective its declared term for the working set
  (:meth:`~ftcontrol.control.strategies.base.Strategy.term_for` the joints known locked)
  (:class:`~ftcontrol.control.strategies.base.Ascent` on a named quantity,
  :class:`~ftcontrol.control.strategies.base.Epigraph` over a named family, or
  :class:`~ftcontrol.control.strategies.base.Hook`, the objective's own hook called with the
  step's :class:`~ftcontrol.control.state.ControlState`); objectives declaring
  :class:`~ftcontrol.control.strategies.base.NoTerm` are left out, and without a null space
  (``n_w <= m``) only hooks are called and no term reaches the QP;
* which limits are boxes (:class:`~ftcontrol.control.limits.BoxBounds`, computed by the
  back-end) and which give rows (:meth:`~ftcontrol.control.limits.Limit.compute_constraint`,
  called at every step);
* what the step must compute: ``dr`` (single-joint gradients), the kinematic Hessian.

At most one objective may bring an epigraph (its rate variable is the QP's one extra variable).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.limits import BoxBounds, Limit
from ftcontrol.control.strategies.base import Ascent, Epigraph, Hook, NoTerm, Strategy, Term
from ftcontrol.errors import InputError

__all__ = ["PlannedTerm", "StepPlan", "build_step_plan"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

_NEEDS_DR = {"min-r", "softmin-r", "weighted-sum-r", "r", "weighted-r", "reduced-w", "pair-r"}
_NEEDS_HESSIAN = {"log-w", "reduced-w"}


class PlannedTerm(NamedTuple):
    """One objective's term in the plan.

    Attributes:
        objective: the objective.
        term: what it declared (:class:`Ascent`, :class:`Epigraph` or :class:`Hook`).
    """

    objective: Strategy
    term: Term


class StepPlan(NamedTuple):
    """The plan of a control step over one working set (see the module docstring).

    Attributes:
        joints: ``(n_w,)`` the working joints (indices into the arm's joints).
        qpos_ids, dof_ids: ``(n_w,)`` their addresses in ``MjData.qpos`` / ``qvel``.
        failed: the arm's joints known to be locked.
        protect: ``(n_w,)`` bool, the working joints the strategies guard against failing.
        protected: ``np.flatnonzero(protect)``.
        weights: ``(n_w,)`` weights ``a_i`` of the working joints.
        redundant: the working joints have a null space (``n_w > m``).
        terms: the terms, in the objectives' order (declared ones only when ``redundant``).
        hooks: every objective whose :class:`Hook` is called at each step.
        boxes: the declared boxes (active ones).
        row_limits: the limits whose rows are asked for at each step.
        needs_dr: the declared terms read ``dr``.
        needs_hessian: the declared terms read the kinematic Hessian (``dw`` or pair gradients).
        epigraph: a declared term is an epigraph.
    """

    joints: IntArray
    qpos_ids: IntArray
    dof_ids: IntArray
    failed: tuple[int, ...]
    protect: NDArray[np.bool_]
    protected: IntArray
    weights: FloatArray
    redundant: bool
    terms: tuple[PlannedTerm, ...]
    hooks: tuple[Strategy, ...]
    boxes: tuple[BoxBounds, ...]
    row_limits: tuple[Limit, ...]
    needs_dr: bool
    needs_hessian: bool
    epigraph: bool


def build_step_plan(
    objectives: Sequence[Strategy],
    limits: Sequence[Limit],
    *,
    index: IntArray,
    qpos_ids: IntArray,
    dof_ids: IntArray,
    n_joints: int,
    m: int,
    protect: NDArray[np.bool_],
    weights: FloatArray,
) -> StepPlan:
    """The plan of the working set ``index`` (pure: reads only the declarations).

    Args:
        objectives: the objectives, in order.
        limits: the limits, already told the working joints (``set_working``).
        index, qpos_ids, dof_ids: the working joints and their MuJoCo addresses.
        n_joints: the arm's joint count ``n``.
        m: the task dimension.
        protect: ``(n_w,)`` the protected working joints.
        weights: ``(n_w,)`` their weights.

    Raises:
        InputError: two objectives declare an epigraph.
    """
    redundant = index.size > m
    working = set(index.tolist())
    failed = tuple(i for i in range(n_joints) if i not in working)
    terms: list[PlannedTerm] = []
    for obj in objectives:
        term = obj.term_for(failed)
        if isinstance(term, Hook) or (redundant and not isinstance(term, NoTerm)):
            terms.append(PlannedTerm(obj, term))
    declared = [t.term for t in terms if isinstance(t.term, (Ascent, Epigraph))]
    epigraphs = [t for t in declared if isinstance(t, Epigraph)]
    if len(epigraphs) > 1:
        raise InputError(f"at most one objective may be an epigraph, got {len(epigraphs)}", field="objectives")
    pair = any(t.quantity == "pair-r" for t in epigraphs) and index.size - m >= 2
    boxes: list[BoxBounds] = []
    rows: list[Limit] = []
    for lim in limits:
        declare = getattr(lim, "box", None)
        if callable(declare):
            box = declare()
            if box is not None:
                boxes.append(box)
        else:
            rows.append(lim)
    return StepPlan(
        index, qpos_ids, dof_ids, failed, protect, np.flatnonzero(protect), weights, redundant, tuple(terms),
        tuple(t.objective for t in terms if isinstance(t.term, Hook)), tuple(boxes), tuple(rows),
        needs_dr=any(t.quantity in _NEEDS_DR and not (t.quantity == "pair-r" and pair) for t in declared),
        needs_hessian=pair or any(t.quantity in _NEEDS_HESSIAN for t in declared),
        epigraph=bool(epigraphs),
    )
