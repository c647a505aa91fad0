"""Analytic gradients of the fault-tolerance measures against central finite differences.

(a) Random smooth matrix functions ``J(q) = A0 + sum_k (B_k sin q_k + C_k cos q_k)`` whose
    Hessian ``H[k] = B_k cos q_k - C_k sin q_k`` is known in closed form;
(b) real arms: the MJCF models in ``models/*.xml`` and the MuJoCo Menagerie iiwa 14,
    with ``H`` from :class:`ftcontrol.core.kinematics.ArmKinematics` and the finite
    differences taken on the measures of the Jacobians at ``q +- h e_k``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from ftcontrol.errors import DimensionError
from ftcontrol.core.gradients import fault_tolerance_gradient
from ftcontrol.core.kinematics import ArmKinematics, load_model
from ftcontrol.core.measures import fault_tolerance
from conftest import MENAGERIE_IIWA, ROOT

FloatArray = NDArray[np.float64]

MODEL_FILES = sorted((ROOT / "models").glob("*.xml"))
H_STEP = 1e-6


def fd_measures(Jfun: Callable[[FloatArray], FloatArray], q: FloatArray, h: float = H_STEP) -> dict[str, FloatArray]:
    """Central differences of ``s = r^2``, ``r``, ``w`` and ``w_i`` in every joint direction.

    Returns arrays laid out like :class:`~ftcontrol.core.gradients.FaultToleranceGradient`:
    ``ds[i, k] = d s_i / d q_k`` etc."""
    n = q.size
    out = {"ds": np.zeros((n, n)), "dr": np.zeros((n, n)), "dw": np.zeros(n), "dw_reduced": np.zeros((n, n))}
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        fp, fm = fault_tolerance(Jfun(q + e)), fault_tolerance(Jfun(q - e))
        out["ds"][:, k] = (fp.r**2 - fm.r**2) / (2 * h)
        out["dr"][:, k] = (fp.r - fm.r) / (2 * h)
        out["dw"][k] = (fp.w - fm.w) / (2 * h)
        out["dw_reduced"][:, k] = (fp.w_reduced - fm.w_reduced) / (2 * h)
    return out


def assert_gradients_match(J: FloatArray, H: FloatArray, fd: dict[str, FloatArray], tol: float = 1e-6) -> None:
    g = fault_tolerance_gradient(J, H)
    ft = fault_tolerance(J)
    assert np.allclose(g.measures.r, ft.r, atol=1e-12)
    assert g.measures.w == pytest.approx(ft.w, rel=1e-12)
    scale_w = max(1.0, ft.w)
    assert np.allclose(g.ds, fd["ds"], atol=tol), np.abs(g.ds - fd["ds"]).max()
    assert np.allclose(g.dr, fd["dr"], atol=tol), np.abs(g.dr - fd["dr"]).max()
    assert np.allclose(g.dw, fd["dw"], atol=tol * scale_w), np.abs(g.dw - fd["dw"]).max()
    assert np.allclose(g.dw_reduced, fd["dw_reduced"], atol=tol * scale_w), np.abs(g.dw_reduced - fd["dw_reduced"]).max()
    # where r_i vanishes, dr_i is a subgradient: checked by test_subgradient_at_intolerant_configuration
    # pseudo-inverse and projector are consistent with J
    n = J.shape[1]
    assert np.allclose(g.projector, np.eye(n) - g.pinv @ J, atol=1e-10)


# --------------------------------------------------------------------------- (a) analytic J(q)
class SmoothJ:
    """``J(q) = A0 + sum_k (B_k sin q_k + C_k cos q_k)`` with analytic ``dJ/dq_k``."""

    def __init__(self, rng: np.random.Generator, m: int, n: int) -> None:
        self.A0 = rng.standard_normal((m, n))
        self.B = 0.5 * rng.standard_normal((n, m, n))
        self.C = 0.5 * rng.standard_normal((n, m, n))

    def J(self, q: FloatArray) -> FloatArray:
        return self.A0 + np.einsum("k,kij->ij", np.sin(q), self.B) + np.einsum("k,kij->ij", np.cos(q), self.C)

    def H(self, q: FloatArray) -> FloatArray:
        return np.cos(q)[:, None, None] * self.B - np.sin(q)[:, None, None] * self.C


shapes = st.integers(1, 6).flatmap(lambda m: st.tuples(st.just(m), st.integers(m + 1, 9)))


@settings(max_examples=100, deadline=None, database=None)
@given(shape=shapes, seed=st.integers(0, 2**32 - 1))
def test_gradient_random_smooth_functions(shape: tuple[int, int], seed: int) -> None:
    m, n = shape
    rng = np.random.default_rng(seed)
    for _ in range(50):  # redraw until well conditioned and away from r_i = 0 or 1
        f = SmoothJ(rng, m, n)
        q = rng.uniform(-np.pi, np.pi, size=n)
        J = f.J(q)
        s = np.linalg.svd(J, compute_uv=False)
        r = fault_tolerance(J).r
        if s[-1] / s[0] > 1e-2 and r.min() > 1e-2 and r.max() < 1 - 1e-6:
            break
    else:
        pytest.skip("no well-conditioned draw")
    assert_gradients_match(J, f.H(q), fd_measures(f.J, q), tol=2e-6)


def test_gradient_shape_check() -> None:
    with pytest.raises(DimensionError):
        fault_tolerance_gradient(np.ones((2, 3)), np.zeros((3, 3, 2)))


def test_gradient_at_intolerant_joint_is_finite() -> None:
    """At r_i = 0 the gradient of r_i is reported as 0 (a subgradient), never NaN."""
    t2 = t3 = 2 * np.pi / 3  # planar 3R, end effector on the base: r = (1, 0, 0)
    a12, a123 = t2, t2 + t3
    J = np.array(
        [
            [-np.sin(a12) - np.sin(a123) - 0.0, -np.sin(a12) - np.sin(a123), -np.sin(a123)],
            [1 + np.cos(a12) + np.cos(a123), np.cos(a12) + np.cos(a123), np.cos(a123)],
        ]
    )
    g = fault_tolerance_gradient(J, np.random.default_rng(0).standard_normal((3, 2, 3)))
    assert np.all(np.isfinite(g.dr)) and np.all(np.isfinite(g.dw_reduced))


# --------------------------------------------------------------------------- (b) real arms
def _model_cases() -> list[tuple[Path, str, str]]:
    cases: list[tuple[Path, str, str]] = []
    for p in MODEL_FILES:
        tasks = ["planar-xy"] if p.stem.startswith("planar") else ["pose", "position"]
        cases += [(p, "ee", t) for t in tasks]
    return cases


def random_good_q(arm: ArmKinematics, rng: np.random.Generator) -> FloatArray:
    """A random configuration inside the joint ranges (shrunk by 10 %) where J is well
    conditioned (sigma_min / sigma_max > 0.02) and every r_i is either > 0.02 or
    structurally zero (< 1e-9: e.g. the elbow joint 4 of the iiwa for a pose task, whose
    locking leaves two spherical joints at a fixed distance, a singular 6-joint arm)."""
    lo = np.where(np.isfinite(arm.range[:, 0]), arm.range[:, 0], -np.pi)
    hi = np.where(np.isfinite(arm.range[:, 1]), arm.range[:, 1], np.pi)
    mid, half = (lo + hi) / 2, 0.45 * (hi - lo)
    for _ in range(200):
        q = rng.uniform(mid - half, mid + half)
        J = arm.evaluate(q, hessian=False).J
        s = np.linalg.svd(J, compute_uv=False)
        r = fault_tolerance(J).r
        if s[-1] / s[0] > 0.02 and np.all((r > 0.02) | (r < 1e-9)):
            return q
    raise AssertionError("no well-conditioned configuration found")


def check_arm(arm: ArmKinematics, seed: int, count: int = 3) -> None:
    rng = np.random.default_rng(seed)

    def Jfun(q: FloatArray) -> FloatArray:
        return arm.evaluate(q, hessian=False).J

    for _ in range(count):
        q = random_good_q(arm, rng)
        st_ = arm.evaluate(q)
        assert st_.H is not None
        s = np.linalg.svd(st_.J, compute_uv=False)
        assert s[-1] / s[0] > 0.02  # well conditioned, away from singularities
        assert_gradients_match(st_.J, st_.H, fd_measures(Jfun, q), tol=2e-6)


@pytest.mark.skipif(not MODEL_FILES, reason="no models/*.xml yet")
@pytest.mark.parametrize(("path", "site", "task"), _model_cases(), ids=lambda v: v.name if isinstance(v, Path) else str(v))
def test_gradient_project_models(path: Path, site: str, task: str) -> None:
    arm = ArmKinematics(load_model(path), site, task)
    assert arm.n > arm.m
    check_arm(arm, seed=zlib.crc32(f"{path.name}:{task}".encode()))


@pytest.mark.parametrize("task", ["pose", "position", "x,y,rz"])
def test_gradient_menagerie_iiwa(task: str) -> None:
    if not MENAGERIE_IIWA.is_file():
        pytest.skip(f"{MENAGERIE_IIWA} not present")
    arm = ArmKinematics(load_model(MENAGERIE_IIWA), "attachment_site", task)
    assert arm.n == 7
    check_arm(arm, seed=len(task), count=4)


def test_iiwa_elbow_structurally_intolerant_for_pose() -> None:
    """Locking joint 4 of an S-R-S arm (iiwa) freezes the shoulder-wrist distance: for the
    6-D pose task r_4 = 0 at every configuration, and the 6 x 6 reduced J is singular."""
    if not MENAGERIE_IIWA.is_file():
        pytest.skip(f"{MENAGERIE_IIWA} not present")
    arm = ArmKinematics(load_model(MENAGERIE_IIWA), "attachment_site", "pose")
    rng = np.random.default_rng(7)
    for _ in range(5):
        J = arm.evaluate(rng.uniform(-1.5, 1.5, 7), hessian=False).J
        assert abs(np.linalg.det(np.delete(J, 3, axis=1))) < 1e-12
        assert fault_tolerance(J).r[3] < 1e-9


def test_subgradient_at_intolerant_configuration() -> None:
    """At t3 = 0 the planar 3R arm is intolerant to joint 1 (r_1 = 0, SPEC value 1): r_1 is
    not differentiable there (like |x|), and dr_1 must be the steepest-ascent direction: a
    one-sided finite difference along it grows like ||dr_1||, and no random unit direction
    grows faster."""

    def Jfun(q: FloatArray) -> FloatArray:
        c = np.cumsum(q)
        J = np.zeros((2, 3))
        for i in range(3):
            J[0, i] = -np.sum(np.sin(c[i:]))
            J[1, i] = np.sum(np.cos(c[i:]))
        return J

    def Hfun(q: FloatArray, h: float = 1e-6) -> FloatArray:
        H = np.zeros((3, 2, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            H[k] = (Jfun(q + e) - Jfun(q - e)) / (2 * h)
        return H

    q = np.array([0.3, 1.1, 0.0])
    g = fault_tolerance_gradient(Jfun(q), Hfun(q))
    assert g.measures.r[0] < 1e-9
    d = g.dr[0]
    speed = float(np.linalg.norm(d))
    assert speed > 0.1
    h = 1e-6
    grow = fault_tolerance(Jfun(q + h * d / speed)).r[0] / h
    assert grow == pytest.approx(speed, rel=1e-4)
    rng = np.random.default_rng(3)
    for _ in range(50):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        assert fault_tolerance(Jfun(q + h * u)).r[0] / h <= speed * (1 + 1e-4)
