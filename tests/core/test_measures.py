"""Tests of :mod:`ftcontrol.core.measures` against independent truth.

Every expected value here is either a number from the paper (Roberts & Maciejewski 1996,
see ``SPEC.md``), a closed form derived by hand, or a brute-force computation done in the
test itself (``sqrt(det(A A^T))`` of the Jacobian with columns deleted, principal minors,
hand-built null spaces). Nothing is copied from the code's own output.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from ftcontrol.core import measures
from ftcontrol.errors import DimensionError, InputError, JointError
from ftcontrol.core.gradients import fault_tolerance_gradient
from ftcontrol.core.measures import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    all_set_relative_manipulability,
    expected_reduced_manipulability,
    fault_tolerance,
    intolerant_joints,
    manipulability,
    null_vector,
    rank,
    reduced_manipulability,
    relative_manipulability,
    set_reduced_manipulability,
    set_relative_manipulability,
    theorem1_intolerant,
    weighted_sum,
    weighted_worst_case,
    worst_case_set,
)

FloatArray = NDArray[np.float64]
INV_SQRT3 = 1.0 / math.sqrt(3.0)
INV_SQRT2 = 1.0 / math.sqrt(2.0)

HYP = settings(max_examples=100, deadline=None, database=None)


# --------------------------------------------------------------------------- helpers
def planar3r_jacobian(t1: float, t2: float, t3: float) -> FloatArray:
    """Analytic 2x3 Jacobian of the planar 3R arm with unit links, task (x, y).

    FK: ``x = c1 + c12 + c123``, ``y = s1 + s12 + s123``; column i is the derivative
    with respect to ``t_i`` (only the links after joint i contribute)."""
    a1, a12, a123 = t1, t1 + t2, t1 + t2 + t3
    return np.array(
        [
            [
                -math.sin(a1) - math.sin(a12) - math.sin(a123),
                -math.sin(a12) - math.sin(a123),
                -math.sin(a123),
            ],
            [
                math.cos(a1) + math.cos(a12) + math.cos(a123),
                math.cos(a12) + math.cos(a123),
                math.cos(a123),
            ],
        ]
    )


def planar3r_position(t1: float, t2: float, t3: float) -> FloatArray:
    """End-effector position of the unit-link planar 3R arm."""
    a1, a12, a123 = t1, t1 + t2, t1 + t2 + t3
    return np.array(
        [math.cos(a1) + math.cos(a12) + math.cos(a123), math.sin(a1) + math.sin(a12) + math.sin(a123)]
    )


def eq22_null_vector(t2: float, t3: float) -> FloatArray:
    """Paper eq. (22): ``[sin t3, -sin t3 - sin(t2+t3), sin t2 + sin(t2+t3)]``."""
    return np.array([math.sin(t3), -math.sin(t3) - math.sin(t2 + t3), math.sin(t2) + math.sin(t2 + t3)])


def w_bruteforce(A: FloatArray) -> float:
    """``sqrt(det(A A^T))`` (0 when A has fewer columns than rows), computed as
    ``|prod diag R|`` of the QR factorisation ``A^T = Q R`` (``A A^T = R^T R``): forming
    ``A A^T`` would square the condition number, and for a nearly singular reduced Jacobian
    (``r_i`` about 1e-5) its determinant is then off by 1e-7 relative."""
    if A.shape[1] < A.shape[0]:
        return 0.0
    R = np.linalg.qr(A.T, mode="r")
    return float(abs(np.prod(np.diag(R))))


def random_orthonormal(rng: np.random.Generator, n: int, k: int) -> FloatArray:
    """``n x k`` matrix with orthonormal columns (QR of a Gaussian matrix)."""
    Q, R = np.linalg.qr(rng.standard_normal((n, k)))
    return Q * np.sign(np.diag(R))


def well_conditioned(rng: np.random.Generator, m: int, n: int) -> FloatArray:
    """Random full-rank ``m x n`` matrix with singular values in ``[0.3, 3]``."""
    k = min(m, n)
    U = random_orthonormal(rng, m, k)
    V = random_orthonormal(rng, n, k)
    s = rng.uniform(0.3, 3.0, size=k)
    return (U * s) @ V.T


def null_basis_independent(J: FloatArray) -> FloatArray:
    """An orthonormal null basis computed in the test: QR of ``[J^T | random]``.

    The last ``n - m`` columns of the complete Q of ``J^T`` span the orthogonal complement
    of the row space (J full row rank)."""
    m, n = J.shape
    Q, _ = np.linalg.qr(J.T, mode="complete")
    return Q[:, m:]


def sin_angle(a: FloatArray, b: FloatArray) -> float:
    """``|sin phi|`` between vectors a and b via the Gram determinant."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 0.0
    c = float(a @ b) / (na * nb)
    return math.sqrt(max(1.0 - c * c, 0.0))


shapes = st.integers(1, 6).flatmap(lambda m: st.tuples(st.just(m), st.integers(m + 1, 9)))
seeds = st.integers(0, 2**32 - 1)


# --------------------------------------------------------------------------- planar 3R
@pytest.mark.parametrize("t", [(0.3, 0.7, -1.2), (-2.0, 1.1, 2.5), (1.0, -0.4, 0.9), (0.0, 2.0, -0.5)])
def test_planar3r_null_vector_eq22(t: tuple[float, float, float]) -> None:
    J = planar3r_jacobian(*t)
    n22 = eq22_null_vector(t[1], t[2])
    assert np.allclose(J @ n22, 0.0, atol=1e-12)
    nv = null_vector(J)
    # parallel (up to sign / scale): |cos| = 1
    cos = abs(float(nv @ n22)) / (np.linalg.norm(nv) * np.linalg.norm(n22))
    assert cos == pytest.approx(1.0, abs=1e-12)
    # unit links: the minors *are* eq. 22, so ||n|| = w and |n_i| = w_i
    assert np.linalg.norm(n22) == pytest.approx(w_bruteforce(J), rel=1e-12)
    for i in range(3):
        assert abs(n22[i]) == pytest.approx(w_bruteforce(np.delete(J, i, axis=1)), abs=1e-12)
    ft = fault_tolerance(J)
    assert np.allclose(ft.w_reduced, np.abs(n22), atol=1e-12)
    assert np.allclose(ft.r, np.abs(n22) / np.linalg.norm(n22), atol=1e-12)


@pytest.mark.parametrize("k", [-1, 0, 1])
@pytest.mark.parametrize("t2", [0.4, 1.3, 2.2, -0.8, -2.7])
def test_planar3r_optimal_lines(k: int, t2: float) -> None:
    t3 = k * math.pi - t2
    J = planar3r_jacobian(0.37, t2, t3)
    assert rank(J) == 2
    r = relative_manipulability(J)
    assert np.allclose(r, INV_SQRT3, atol=1e-12)  # all equal: the optimum sqrt((n-m)/n)
    assert fault_tolerance(J).min_r == pytest.approx(INV_SQRT3, abs=1e-12)


def test_planar3r_global_max_on_grid() -> None:
    g = np.linspace(-math.pi, math.pi, 181)
    best = -1.0
    for t2 in g:
        for t3 in g:
            ft = fault_tolerance(planar3r_jacobian(0.0, float(t2), float(t3)))
            if ft.rank < 2:  # the 9 exactly singular configurations t2, t3 in {0, +-pi}
                assert abs(math.sin(t2)) < 1e-12 and abs(math.sin(t3)) < 1e-12
                continue
            assert ft.min_r <= INV_SQRT3 + 1e-12
            best = max(best, ft.min_r)
    assert best == pytest.approx(INV_SQRT3, abs=1e-9)


def test_planar3r_random_never_exceeds_bound() -> None:
    rng = np.random.default_rng(3)
    for t1, t2, t3 in rng.uniform(-math.pi, math.pi, size=(3000, 3)):
        assert fault_tolerance(planar3r_jacobian(t1, t2, t3)).min_r <= INV_SQRT3 + 1e-12


@pytest.mark.parametrize("t1", [0.0, 0.9, -2.1])
def test_planar3r_end_effector_on_base(t1: float) -> None:
    t = (t1, 2 * math.pi / 3, 2 * math.pi / 3)
    assert np.allclose(planar3r_position(*t), 0.0, atol=1e-12)
    J = planar3r_jacobian(*t)
    assert np.allclose(J[:, 0], 0.0, atol=1e-12)  # j_1 = 0
    r = relative_manipulability(J)
    assert np.allclose(r, [1.0, 0.0, 0.0], atol=1e-9)
    assert intolerant_joints(r) == [1, 2]
    assert theorem1_intolerant(J) == [1, 2]
    assert measures.fault_tolerant_joints(r) == [0]


@pytest.mark.parametrize("k", [-1, 0, 1])
@pytest.mark.parametrize("t2", [0.5, -1.7, 2.4])
def test_planar3r_t3_k_pi_intolerant_joint1(k: int, t2: float) -> None:
    J = planar3r_jacobian(0.2, t2, k * math.pi)
    assert rank(J) == 2
    r = relative_manipulability(J)
    assert r[0] == pytest.approx(0.0, abs=1e-9)
    assert 0 in intolerant_joints(r)
    assert 0 in theorem1_intolerant(J)
    # the reduced arm (joints 2, 3 only) is singular: brute force
    assert abs(float(np.linalg.det(J[:, 1:]))) == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------- eq. 25 / eq. 31
J25 = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]])
S = INV_SQRT2
J31 = np.array([[1.0, S, 0.0, -S], [0.0, S, 1.0, S]])
# hand-derived orthonormal null bases (rows are N_i)
N25 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]) * S  # x1 = x3, x2 = x4


def test_eq25_values() -> None:
    assert manipulability(J25) == pytest.approx(2.0)
    assert np.allclose(relative_manipulability(J25), S, atol=1e-12)
    assert np.allclose(reduced_manipulability(J25), 2.0 * S, atol=1e-12)
    expected = {(0, 1): 0.5, (0, 2): 0.0, (0, 3): 0.5, (1, 2): 0.5, (1, 3): 0.0, (2, 3): 0.5}
    got = all_set_relative_manipulability(J25, 2)
    assert set(got) == set(expected)
    for F, v in expected.items():
        assert got[F] == pytest.approx(v, abs=1e-12)
        assert set_relative_manipulability(J25, F) == pytest.approx(v, abs=1e-12)
        assert set_reduced_manipulability(J25, F) == pytest.approx(2.0 * v, abs=1e-12)
        # brute force
        assert w_bruteforce(np.delete(J25, F, axis=1)) / 2.0 == pytest.approx(v, abs=1e-12)
        # two-failure formula on the hand-built basis
        i, j = F
        formula = np.linalg.norm(N25[i]) * np.linalg.norm(N25[j]) * sin_angle(N25[i], N25[j])
        assert formula == pytest.approx(v, abs=1e-12)
    worst = worst_case_set(J25, 2)
    assert worst.joints == (0, 2)
    assert worst.r == pytest.approx(0.0, abs=1e-12)
    assert worst.w == pytest.approx(0.0, abs=1e-12)
    assert J25 @ N25 == pytest.approx(np.zeros((2, 2)))


def test_eq31_values() -> None:
    assert manipulability(J31) == pytest.approx(2.0)
    r = relative_manipulability(J31)
    assert np.allclose(r, S, atol=1e-12)  # 70.71 %
    assert 100 * r.min() == pytest.approx(70.71, abs=0.01)
    expected = {(0, 2): 0.5, (1, 3): 0.5}
    other = 1.0 / (2.0 * math.sqrt(2.0))
    got = all_set_relative_manipulability(J31, 2)
    assert len(got) == 6
    N = null_basis_independent(J31)
    for F in itertools.combinations(range(4), 2):
        v = expected.get(F, other)
        assert got[F] == pytest.approx(v, abs=1e-12)
        assert set_relative_manipulability(J31, F) == pytest.approx(v, abs=1e-12)
        assert w_bruteforce(np.delete(J31, F, axis=1)) / 2.0 == pytest.approx(v, abs=1e-12)
        i, j = F
        formula = np.linalg.norm(N[i]) * np.linalg.norm(N[j]) * sin_angle(N[i], N[j])
        assert formula == pytest.approx(v, abs=1e-12)
    worst = worst_case_set(J31, 2)
    assert worst.r == pytest.approx(other, abs=1e-12)
    assert worst.joints in {(0, 1), (0, 3), (1, 2), (2, 3)}  # four pairs tie (up to rounding)
    # optimal for one failure: all equal to sqrt((n-m)/n)
    assert r.min() == pytest.approx(math.sqrt(2 / 4))
    # three failures exceed the redundancy
    assert all(v == 0.0 for v in all_set_relative_manipulability(J31, 3).values())


def test_sets_basics() -> None:
    assert set_relative_manipulability(J31, []) == 1.0
    with pytest.raises(JointError):
        set_relative_manipulability(J31, [4])
    with pytest.raises(JointError):
        set_relative_manipulability(J31, [1, 1])
    with pytest.raises(DimensionError):
        all_set_relative_manipulability(J31, 0)
    with pytest.raises(DimensionError):
        worst_case_set(J31, 5)


# --------------------------------------------------------------------------- random full rank
@HYP
@given(shape=shapes, seed=seeds)
def test_random_theorem2(shape: tuple[int, int], seed: int) -> None:
    m, n = shape
    rng = np.random.default_rng(seed)
    J = well_conditioned(rng, m, n)
    ft = fault_tolerance(J)
    w = w_bruteforce(J)
    assert ft.rank == m
    assert ft.w == pytest.approx(w, rel=1e-10)
    assert manipulability(J) == pytest.approx(w, rel=1e-10)
    assert float(np.sum(ft.r**2)) == pytest.approx(n - m, abs=1e-10)
    for i in range(n):
        wi = w_bruteforce(np.delete(J, i, axis=1))
        assert ft.w_reduced[i] == pytest.approx(wi, rel=1e-8, abs=1e-12)
        assert ft.r[i] == pytest.approx(wi / w, rel=1e-8, abs=1e-12)
    # r_i^2 = P_ii with P = I - J^T (J J^T)^-1 J
    P = np.eye(n) - J.T @ np.linalg.solve(J @ J.T, J)
    assert np.allclose(ft.r**2, np.diag(P), atol=1e-10)
    # the returned basis is an orthonormal null basis
    assert np.allclose(J @ ft.null_basis, 0.0, atol=1e-10)
    assert np.allclose(ft.null_basis.T @ ft.null_basis, np.eye(n - m), atol=1e-10)


@HYP
@given(shape=shapes, seed=seeds)
def test_random_theorem3(shape: tuple[int, int], seed: int) -> None:
    m, n = shape
    rng = np.random.default_rng(seed)
    J = well_conditioned(rng, m, n)
    w = w_bruteforce(J)
    d = n - m
    # a random failure set of size <= d, and one of size > d (when possible)
    f = int(rng.integers(1, d + 1))
    F = sorted(rng.choice(n, size=f, replace=False).tolist())
    assert set_relative_manipulability(J, F) == pytest.approx(
        w_bruteforce(np.delete(J, F, axis=1)) / w, rel=1e-8, abs=1e-10
    )
    assert set_reduced_manipulability(J, F) == pytest.approx(w_bruteforce(np.delete(J, F, axis=1)), rel=1e-8, abs=1e-10)
    if d + 1 <= n:
        G = sorted(rng.choice(n, size=int(rng.integers(d + 1, n + 1)), replace=False).tolist())
        assert set_relative_manipulability(J, G) == 0.0
        assert set_reduced_manipulability(J, G) == 0.0
    # Cauchy-Binet: sum over f-subsets of r_F^2 = C(d, f); = 1 for f = d
    for ff in range(1, min(d, 4) + 1):
        total = sum(v**2 for v in all_set_relative_manipulability(J, ff).values())
        assert total == pytest.approx(math.comb(d, ff), rel=1e-9)
    total_d = sum(v**2 for v in all_set_relative_manipulability(J, d).values())
    assert total_d == pytest.approx(1.0, rel=1e-9)
    # two-failure formula with a basis computed in the test
    if d >= 2:
        N = null_basis_independent(J)
        i, j = F[0], (F[0] + 1) % n
        formula = np.linalg.norm(N[i]) * np.linalg.norm(N[j]) * sin_angle(N[i], N[j])
        assert set_relative_manipulability(J, [i, j]) == pytest.approx(formula, rel=1e-8, abs=1e-10)
    # worst case set is the true minimum over the brute-force values
    ws = worst_case_set(J, f)
    brute = min(w_bruteforce(np.delete(J, list(G2), axis=1)) / w for G2 in itertools.combinations(range(n), f))
    assert ws.r == pytest.approx(brute, rel=1e-8, abs=1e-10)
    assert ws.w == pytest.approx(brute * w, rel=1e-8, abs=1e-10)


@HYP
@given(shape=shapes, seed=seeds)
def test_random_row_invariance(shape: tuple[int, int], seed: int) -> None:
    m, n = shape
    rng = np.random.default_rng(seed)
    J = well_conditioned(rng, m, n)
    r = relative_manipulability(J)
    w = manipulability(J)
    D = np.diag(rng.uniform(0.1, 10.0, size=m))
    R = random_orthonormal(rng, m, m)
    T = R @ np.diag(rng.uniform(0.5, 2.0, size=m)) @ random_orthonormal(rng, m, m)
    for M in (D, R, T):
        assert np.allclose(relative_manipulability(M @ J), r, atol=1e-9)
        assert manipulability(M @ J) == pytest.approx(abs(np.linalg.det(M)) * w, rel=1e-9)
    if n - m >= 2:
        F = [0, n - 1]
        assert set_relative_manipulability(T @ J, F) == pytest.approx(set_relative_manipulability(J, F), abs=1e-9)


# --------------------------------------------------------------------------- singular
def e_p_principal_minors(G: FloatArray, p: int) -> float:
    """Sum of all ``p x p`` principal minors of G = the p-th elementary symmetric
    function of its eigenvalues (the product of the nonzero ones when rank G = p)."""
    k = G.shape[0]
    return sum(float(np.linalg.det(G[np.ix_(idx, idx)])) for idx in itertools.combinations(range(k), p))


def all_finite(ft: measures.FaultTolerance) -> bool:
    return all(np.all(np.isfinite(np.asarray(x, dtype=float))) for x in ft)


@HYP
@given(shape=shapes.filter(lambda s: s[0] >= 2), seed=seeds, data=st.data())
def test_rank_deficient(shape: tuple[int, int], seed: int, data: st.DataObject) -> None:
    m, n = shape
    p = data.draw(st.integers(1, m - 1), label="p")
    rng = np.random.default_rng(seed)
    J = well_conditioned(rng, m, p) @ well_conditioned(rng, p, n)  # rank p, well conditioned factors
    ft = fault_tolerance(J)
    assert all_finite(ft)
    assert ft.rank == p == rank(J)
    assert ft.null_basis.shape == (n, n - p)
    assert float(np.sum(ft.r**2)) == pytest.approx(n - p, abs=1e-9)
    w = math.sqrt(e_p_principal_minors(J @ J.T, p))
    assert ft.w == pytest.approx(w, rel=1e-8)
    assert manipulability(J) == pytest.approx(w, rel=1e-8)
    assert w_bruteforce(J) == pytest.approx(0.0, abs=1e-6 * max(w, 1.0))  # the full-rank w is 0
    for i in range(n):
        si = np.linalg.svd(np.delete(J, i, axis=1), compute_uv=False)
        wi = float(np.prod(si[:p]))
        assert ft.w_reduced[i] == pytest.approx(wi, rel=1e-7, abs=1e-10)
        assert ft.r[i] == pytest.approx(wi / w, rel=1e-7, abs=1e-10)
    for F in itertools.combinations(range(n), min(2, n - p)):
        v = set_relative_manipulability(J, F)
        assert math.isfinite(v) and 0.0 <= v <= 1.0 + 1e-12
    g = fault_tolerance_gradient(J, rng.standard_normal((n, m, n)))
    assert all(np.all(np.isfinite(np.asarray(x, dtype=float))) for x in g[1:])


@pytest.mark.parametrize("shape", [(2, 3), (6, 7), (3, 8)])
def test_zero_matrix(shape: tuple[int, int]) -> None:
    m, n = shape
    Z = np.zeros(shape)
    ft = fault_tolerance(Z)
    assert all_finite(ft)
    assert ft.rank == 0 and ft.w == 0.0
    assert np.allclose(ft.r, 1.0)
    assert np.all(ft.w_reduced == 0.0)
    assert ft.null_basis.shape == (n, n)
    assert manipulability(Z) == 0.0
    assert set_reduced_manipulability(Z, [0]) == 0.0


@pytest.mark.parametrize("seed", range(5))
def test_zero_column(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, n = 3, 6
    k = int(rng.integers(n))
    J = well_conditioned(rng, m, n)
    J[:, k] = 0.0
    ft = fault_tolerance(J)
    assert ft.rank == m
    assert ft.r[k] == pytest.approx(1.0, abs=1e-12)
    assert ft.w_reduced[k] == pytest.approx(w_bruteforce(J), rel=1e-10)
    w = w_bruteforce(J)
    for i in range(n):
        assert ft.r[i] == pytest.approx(w_bruteforce(np.delete(J, i, axis=1)) / w, abs=1e-10)
    assert k not in intolerant_joints(ft.r)


def test_rank_tolerance_documented_by_default_rtol() -> None:
    """A singular value counts iff it exceeds ``DEFAULT_RTOL * sigma_1`` (and DEFAULT_ATOL)."""
    rng = np.random.default_rng(0)
    U = random_orthonormal(rng, 2, 2)
    V = random_orthonormal(rng, 4, 2)
    for s1 in (1.0, 1e3, 1e-3):
        below = (U * [s1, 0.5 * DEFAULT_RTOL * s1]) @ V.T
        above = (U * [s1, 2.0 * DEFAULT_RTOL * s1]) @ V.T
        assert rank(below) == 1 and fault_tolerance(below).rank == 1
        assert rank(above) == 2 and fault_tolerance(above).rank == 2
        assert float(np.sum(fault_tolerance(below).r ** 2)) == pytest.approx(3.0, abs=1e-9)
        assert float(np.sum(fault_tolerance(above).r ** 2)) == pytest.approx(2.0, abs=1e-6)
        assert manipulability(below) == pytest.approx(s1, rel=1e-9)
        # a looser tolerance turns the second one into a rank drop too
        assert rank(above, rtol=1e-6) == 1
    tiny = (U * [0.5 * DEFAULT_ATOL, 0.4 * DEFAULT_ATOL]) @ V.T
    assert rank(tiny) == 0 and manipulability(tiny) == 0.0
    assert np.allclose(relative_manipulability(tiny), 1.0)


# --------------------------------------------------------------------------- weighted criteria
def test_weighted_criteria_by_hand() -> None:
    r = [0.5, 0.8, 0.2]
    a = [1.0, 0.5, 3.0]
    assert weighted_worst_case(r, a) == pytest.approx(min(0.5, 0.4, 0.6))
    assert weighted_sum(r, a) == pytest.approx(0.5 + 0.4 + 0.6)
    assert weighted_worst_case(r, [1, 1, 1]) == pytest.approx(0.2)
    assert weighted_worst_case(r, [1, 1, 0]) == pytest.approx(0.0)
    assert expected_reduced_manipulability([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]) == pytest.approx(0.1 + 0.4 + 0.9)
    assert expected_reduced_manipulability([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]) == 0.0
    # on eq. 31: all r_i = 1/sqrt(2), w = 2 -> w_i = sqrt(2)
    ft = fault_tolerance(J31)
    assert weighted_sum(ft.r, [1, 2, 3, 4]) == pytest.approx(10 * S)
    assert expected_reduced_manipulability(ft.w_reduced, [0.25] * 4) == pytest.approx(math.sqrt(2.0))


@pytest.mark.parametrize(
    "a",
    [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [1.0, -0.1, 1.0], [1.0, float("nan"), 1.0], [1.0, float("inf"), 1.0]],
)
def test_weighted_bad_weights(a: list[float]) -> None:
    r = [0.5, 0.5, 0.5]
    with pytest.raises(DimensionError):
        weighted_worst_case(r, a)
    with pytest.raises(DimensionError):
        weighted_sum(r, a)
    with pytest.raises(DimensionError):
        expected_reduced_manipulability(r, a)


def test_bad_inputs() -> None:
    with pytest.raises(DimensionError):
        expected_reduced_manipulability([1.0, 1.0], [0.7, 0.6])  # probabilities sum > 1
    bad = J31.copy()
    bad[0, 1] = float("nan")
    for fn in (fault_tolerance, manipulability, relative_manipulability, rank, null_vector):
        with pytest.raises(DimensionError):
            fn(bad)
    with pytest.raises(DimensionError):
        fault_tolerance(np.ones(4))
    with pytest.raises(DimensionError):
        fault_tolerance(np.zeros((0, 3)))
    with pytest.raises(DimensionError):
        null_vector(np.ones((2, 4)))
    assert issubclass(DimensionError, InputError)
