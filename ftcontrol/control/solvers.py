"""Solving a :class:`~ftcontrol.control.problem.ControlProblem`: through qpsolvers with any
of :data:`~ftcontrol.control.config.SOLVERS`, or with :class:`WarmOSQP`, one OSQP solver kept
warm across control steps."""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from ftcontrol.control.problem import ControlProblem

__all__ = ["WarmOSQP", "daqp_inputs", "solve_control_problem", "solve_daqp"]

FloatArray = NDArray[np.float64]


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


_DAQP_INF = 1e30  # qpsolvers' stand-in for a missing bound


def daqp_inputs(problem: ControlProblem) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.intc]]:
    """``(H, f, A, bupper, blower, sense)`` as qpsolvers passes them to ``daqp.solve``: box
    rows first, then ``G`` (lower bound ``-1e30``), then ``A`` with sense 5 = equality."""
    n = problem.q.size
    G, A = problem.G, problem.A
    mineq = 0 if G is None else G.shape[0]
    meq = 0 if A is None else A.shape[0]
    ms = problem.lb.size
    mtot = ms + mineq + meq
    bupper = np.empty(mtot)
    blower = np.full(mtot, -_DAQP_INF)
    bupper[:ms] = problem.ub
    blower[:ms] = problem.lb
    Atot = np.empty((mineq + meq, n))
    if mineq:
        assert G is not None and problem.h is not None
        Atot[:mineq] = G
        bupper[ms : ms + mineq] = problem.h
    if meq:
        assert A is not None and problem.b is not None
        Atot[mineq:] = A
        bupper[ms + mineq :] = problem.b
    sense = np.zeros(mtot, dtype=np.intc)
    sense[ms + mineq :] = 5
    return problem.P, problem.q, Atot, bupper, blower, sense


def solve_daqp(problem: ControlProblem) -> FloatArray | None:
    """Solve with DAQP called directly on :func:`daqp_inputs`, without qpsolvers' per-call
    problem object, checks and conversions. Same input to the same solver call, so the same
    solution, bit for bit, as ``solve_control_problem(problem, "daqp")`` (the reference, tested)."""
    import daqp

    try:
        x, _, exitflag, _ = daqp.solve(*daqp_inputs(problem), primal_start=None)
    except Exception:  # solver-side failure counts as "no solution"
        return None
    if exitflag <= 0 or x is None or not np.all(np.isfinite(x)):
        return None
    return np.asarray(x, dtype=np.float64)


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
