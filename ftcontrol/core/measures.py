"""Local fault-tolerance measures of Roberts and Maciejewski (IEEE T-RA 12(4), 1996).

Notation (as in ``docs/measures.md``): ``J`` is the ``m x n`` task Jacobian, ``iJ`` is ``J`` with
column ``i`` removed (joint ``i`` locked), ``FJ`` is ``J`` without the columns of a set
``F`` of locked joints.

* Manipulability (Yoshikawa) ``w(J) = sqrt(det(J J^T)) = sigma_1 ... sigma_m``.
* Reduced manipulability ``w_i = w(iJ)``; relative manipulability index
  ``r_i = w_i / w(J) = ||N_i||`` (Theorem 2) where ``N_i`` is row ``i`` of an orthonormal
  null-space basis ``V2`` (``n x (n-m)``); equivalently ``r_i^2 = P_ii`` with
  ``P = I - J^+ J``; ``sum_i r_i^2 = n - m``.
* Multiple failures (Theorem 3): ``r_F = sqrt(det(N_F^T N_F))`` for ``|F| <= n - m``,
  else 0; ``w_F = r_F w``.

Singular and near-singular Jacobians (paper, Section V): the rank ``p`` is the number of
singular values larger than ``rtol * sigma_1`` (and larger than ``atol``). With ``p < m``
every quantity above is replaced by its *constrained* version: ``w`` is the product of
the ``p`` nonzero singular values, ``V2`` holds the ``n - p`` null vectors, and
``w_i``/``w_F`` are the products of the ``p`` largest singular values of the reduced
Jacobian. The identities ``r_i = w_i / w`` and ``sum_i r_i^2 = n - p`` then still hold,
and nothing is ever divided by zero: a zero Jacobian has ``p = 0``, ``w = 0`` and
``r_i = 1`` (the whole joint space is null space).

Units: ``w`` has the units of the Jacobian's determinant (for a pose task with linear rows
scaled by ``1/L`` it is dimensionless per radian); ``r_i`` and ``r_F`` are dimensionless,
in ``[0, 1]``, and invariant to any invertible transformation of the task rows.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.errors import DimensionError, JointError

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "FaultTolerance",
    "WorstSet",
    "as_jacobian",
    "expected_reduced_manipulability",
    "fault_tolerance",
    "fault_tolerant_joints",
    "intolerant_joints",
    "manipulability",
    "measures_from_svd",
    "null_vector",
    "rank",
    "reduced_manipulability",
    "relative_manipulability",
    "set_reduced_manipulability",
    "set_relative_manipulability",
    "all_set_relative_manipulability",
    "theorem1_intolerant",
    "weighted_sum",
    "weighted_worst_case",
    "worst_case_set",
]

DEFAULT_RTOL: float = 1e-9
"""Rank tolerance relative to the largest singular value: ``sigma_k > DEFAULT_RTOL * sigma_1``."""

DEFAULT_ATOL: float = 1e-12
"""Absolute rank tolerance: a Jacobian whose largest singular value is below this has rank 0."""

INTOLERANT_TOL: float = 1e-6
"""``r_i`` (or ``r_F``) at or below this counts as fault intolerant (locking leaves the arm singular)."""

FloatArray = NDArray[np.float64]


class FaultTolerance(NamedTuple):
    """All single-failure measures of one Jacobian, from one SVD.

    Attributes:
        singular_values: ``(min(m, n),)`` singular values of ``J``, descending.
        rank: numerical rank ``p`` (see module docstring for the tolerance).
        w: (constrained) manipulability, product of the ``p`` nonzero singular values.
        null_basis: ``(n, n - p)`` orthonormal basis ``V2`` of the null space;
            row ``i`` is ``N_i``.
        r: ``(n,)`` relative manipulability indices ``r_i = ||N_i||``.
        w_reduced: ``(n,)`` reduced manipulabilities ``w_i = r_i w``.
    """

    singular_values: FloatArray
    rank: int
    w: float
    null_basis: FloatArray
    r: FloatArray
    w_reduced: FloatArray

    @property
    def redundancy(self) -> int:
        """Degree of redundancy ``n - p`` (``n - m`` at full row rank)."""
        return int(self.null_basis.shape[1])

    @property
    def min_r(self) -> float:
        """Worst-case relative manipulability ``min_i r_i``."""
        return float(self.r.min()) if self.r.size else 0.0

    @property
    def min_w_reduced(self) -> float:
        """Worst-case reduced manipulability ``min_i w_i``."""
        return float(self.w_reduced.min()) if self.w_reduced.size else 0.0


class WorstSet(NamedTuple):
    """The failure set of a given size that leaves the least relative manipulability.

    Attributes:
        joints: indices of the locked joints (sorted, 0-based).
        r: ``r_F`` of that set.
        w: ``w_F = r_F w`` of that set.
    """

    joints: tuple[int, ...]
    r: float
    w: float


def as_jacobian(J: ArrayLike, *, name: str = "J") -> FloatArray:
    """Validate and convert to a finite 2-D float array ``(m, n)``.

    Raises:
        DimensionError: if ``J`` is not 2-D, is empty or holds a NaN or infinity.
    """
    A = np.asarray(J, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] == 0 or A.shape[1] == 0:
        raise DimensionError(f"must be a non-empty 2-D matrix, got shape {A.shape}", field=name)
    if not np.all(np.isfinite(A)):
        raise DimensionError("holds a NaN or infinite entry", field=name)
    return A


def _rank_from_sv(s: NDArray[np.floating[Any]], rtol: float, atol: float) -> int:
    sl = s.tolist()
    if not sl or sl[0] <= atol:
        return 0
    thr = max(rtol * sl[0], atol)
    return sum(1 for x in sl if x > thr)


def rank(J: ArrayLike, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> int:
    """Numerical rank: the number of singular values ``> max(rtol * sigma_1, atol)``."""
    s = np.linalg.svd(as_jacobian(J), compute_uv=False)
    return _rank_from_sv(s, rtol, atol)


def _constrained_w(s: NDArray[np.floating[Any]], p: int) -> float:
    """Product of the ``p`` largest singular values (0.0 for ``p = 0``)."""
    return math.prod(s[:p].tolist()) if p > 0 else 0.0


def fault_tolerance(J: ArrayLike, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> FaultTolerance:
    """Compute ``w``, ``r_i``, ``w_i`` and the null basis of ``J`` from one full SVD.

    Args:
        J: ``(m, n)`` task Jacobian.
        rtol, atol: rank tolerances (see :data:`DEFAULT_RTOL`).

    Returns:
        A :class:`FaultTolerance`. For ``n <= p`` (no redundancy) the null basis is empty and
        all ``r_i = 0``.
    """
    _, s, Vt = np.linalg.svd(as_jacobian(J), full_matrices=True)
    return measures_from_svd(s, Vt, rtol, atol)


def measures_from_svd(
    s: FloatArray, Vt: FloatArray, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> FaultTolerance:
    """:class:`FaultTolerance` from the singular values ``s`` and the full ``(n, n)`` right
    singular vectors ``Vt`` of a Jacobian (``numpy.linalg.svd(J, full_matrices=True)``):
    the one place where the rank rule, ``w`` and ``r_i = ||N_i||`` are computed."""
    p = _rank_from_sv(s, rtol, atol)
    w = _constrained_w(s, p)
    V2 = Vt[p:].T.copy()  # (n, n - p)
    r = np.sqrt((V2 * V2).sum(axis=1))  # zeros when n - p = 0
    np.minimum(r, 1.0, out=r)
    return FaultTolerance(s, p, w, V2, r, r * w)


def manipulability(J: ArrayLike, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> float:
    """Yoshikawa manipulability ``w = sqrt(det(J J^T)) = sigma_1 ... sigma_m``.

    When ``J`` is rank deficient (rank ``p < m``) this is the constrained manipulability of
    the paper's Section V, the product of the ``p`` nonzero singular values (0 for ``p = 0``);
    ``sqrt(det(J J^T))`` itself would be 0 there. Check :func:`rank` to tell the two apart."""
    s = np.linalg.svd(as_jacobian(J), compute_uv=False)
    return _constrained_w(s, _rank_from_sv(s, rtol, atol))


def relative_manipulability(J: ArrayLike, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> FloatArray:
    """Relative manipulability indices ``r_i = w(iJ) / w(J) = ||N_i||``, shape ``(n,)``."""
    return fault_tolerance(J, rtol=rtol, atol=atol).r


def reduced_manipulability(J: ArrayLike, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> FloatArray:
    """Reduced manipulabilities ``w_i = w(iJ) = r_i w(J)``, shape ``(n,)``."""
    return fault_tolerance(J, rtol=rtol, atol=atol).w_reduced


def _check_set(F: Iterable[int], n: int) -> tuple[int, ...]:
    idx = tuple(sorted(int(i) for i in F))
    for i in idx:
        if not 0 <= i < n:
            raise JointError(f"joint index {i} out of range 0..{n - 1}", field="failure set")
    if len(set(idx)) != len(idx):
        raise JointError(f"repeated joint in failure set {list(idx)}", field="failure set")
    return idx


def _set_r_from_basis(V2: FloatArray, F: Sequence[int]) -> float:
    f = len(F)
    if f == 0:
        return 1.0
    if f > V2.shape[1]:
        return 0.0
    NF = V2[list(F)]  # (f, n - p): rows N_i for i in F
    d = float(np.linalg.det(NF @ NF.T))
    return math.sqrt(max(d, 0.0))


def set_relative_manipulability(
    J: ArrayLike, F: Iterable[int], *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> float:
    """Relative manipulability ``r_F = w(FJ)/w(J) = sqrt(det(N_F^T N_F))`` after locking the
    joints in ``F`` (Theorem 3); 0 when ``|F|`` exceeds the degree of redundancy."""
    ft = fault_tolerance(J, rtol=rtol, atol=atol)
    return _set_r_from_basis(ft.null_basis, _check_set(F, ft.null_basis.shape[0]))


def set_reduced_manipulability(
    J: ArrayLike, F: Iterable[int], *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> float:
    """Reduced manipulability ``w_F = r_F w(J)`` after locking the joints in ``F``."""
    ft = fault_tolerance(J, rtol=rtol, atol=atol)
    return ft.w * _set_r_from_basis(ft.null_basis, _check_set(F, ft.null_basis.shape[0]))


def all_set_relative_manipulability(
    J: ArrayLike | FaultTolerance, f: int, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> dict[tuple[int, ...], float]:
    """``r_F`` for every ``f``-subset ``F`` of the joints, keyed by the sorted index tuple."""
    ft = J if isinstance(J, FaultTolerance) else fault_tolerance(J, rtol=rtol, atol=atol)
    n = ft.null_basis.shape[0]
    if not 1 <= f <= n:
        raise DimensionError(f"failure set size must be in 1..{n}, got {f}", field="failures")
    return {F: _set_r_from_basis(ft.null_basis, F) for F in itertools.combinations(range(n), f)}


def worst_case_set(
    J: ArrayLike | FaultTolerance, f: int, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> WorstSet:
    """The ``f``-subset of joints with the smallest ``r_F`` (ties: the first in
    lexicographic order)."""
    ft = J if isinstance(J, FaultTolerance) else fault_tolerance(J, rtol=rtol, atol=atol)
    sets = all_set_relative_manipulability(ft, f)
    F = min(sets, key=lambda k: sets[k])
    return WorstSet(F, sets[F], sets[F] * ft.w)


def _weights(a: ArrayLike, n: int, name: str) -> FloatArray:
    w = np.asarray(a, dtype=np.float64).reshape(-1)
    if w.shape != (n,):
        raise DimensionError(f"needs {n} entries, got {w.size}", field=name)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise DimensionError(f"entries must be finite and >= 0, got {w.tolist()}", field=name)
    return w


def weighted_worst_case(r: ArrayLike, a: ArrayLike) -> float:
    """Weighted worst-case criterion ``min_i a_i r_i`` (paper eq. 9), ``a_i >= 0``."""
    rr = np.asarray(r, dtype=np.float64).reshape(-1)
    return float(np.min(_weights(a, rr.size, "weights") * rr))


def weighted_sum(r: ArrayLike, a: ArrayLike) -> float:
    """Weighted sum criterion ``sum_i a_i r_i`` (paper eq. 10), ``a_i >= 0``."""
    rr = np.asarray(r, dtype=np.float64).reshape(-1)
    return float(_weights(a, rr.size, "weights") @ rr)


def expected_reduced_manipulability(w_reduced: ArrayLike, p: ArrayLike) -> float:
    """Expected reduced manipulability ``sum_i p_i w_i`` for failure probabilities ``p_i``
    (given that exactly one joint fails; ``p`` must be >= 0 and sum to at most 1)."""
    wr = np.asarray(w_reduced, dtype=np.float64).reshape(-1)
    pp = _weights(p, wr.size, "probabilities")
    if pp.sum() > 1.0 + 1e-9:
        raise DimensionError(f"probabilities sum to {pp.sum():.6g} > 1", field="probabilities")
    return float(pp @ wr)


def intolerant_joints(r: ArrayLike, *, tol: float = INTOLERANT_TOL) -> list[int]:
    """Indices ``i`` with ``r_i <= tol``: locking joint ``i`` leaves the arm singular."""
    return [int(i) for i in np.flatnonzero(np.asarray(r) <= tol)]


def fault_tolerant_joints(r: ArrayLike, *, tol: float = INTOLERANT_TOL) -> list[int]:
    """Complement of :func:`intolerant_joints`."""
    return [int(i) for i in np.flatnonzero(np.asarray(r) > tol)]


def null_vector(J: ArrayLike) -> FloatArray:
    """The null vector of an ``m x (m+1)`` Jacobian (one degree of redundancy) built from
    minors: ``n_i = (-1)^(i+1) det(iJ)`` (1-based ``i``). Then ``J n = 0``,
    ``w(J) = ||n||`` and ``w_i = |n_i|``.

    Raises:
        DimensionError: if ``J`` is not ``m x (m + 1)``.
    """
    A = as_jacobian(J)
    m, n = A.shape
    if n != m + 1:
        raise DimensionError(f"null_vector needs an m x (m+1) matrix, got {m} x {n}", field="J")
    out = np.empty(n)
    for i in range(n):
        out[i] = (-1.0) ** i * np.linalg.det(np.delete(A, i, axis=1))
    return out


def theorem1_intolerant(J: ArrayLike, *, tol: float = INTOLERANT_TOL) -> list[int]:
    """Theorem 1 (one degree of redundancy): the configuration is fault intolerant with
    respect to joint ``i`` iff the ``i``-th component of the null vector vanishes.
    ``tol`` is relative to ``||n|| = w(J)`` (absolute when ``w = 0``)."""
    nv = null_vector(J)
    scale = float(np.linalg.norm(nv))
    thr = tol * scale if scale > 0 else tol
    return [int(i) for i in np.flatnonzero(np.abs(nv) <= thr)]
