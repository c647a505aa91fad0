"""Tests of the QP controller against independent truth: finite differences, brute-force
determinants, closed-form least squares and enumerated active sets."""

from __future__ import annotations

import itertools
import math
import zlib

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from ftcontrol.control import (
    STRATEGIES,
    ControllerConfig,
    FaultTolerantController,
    ControlState,
    StrategyTerms,
    WarmOSQP,
    build_control_problem,
    build_slack_problem,
    make_strategy,
    pair_gradients,
    solve_control_problem,
)
from ftcontrol.errors import InputError
from ftcontrol.core.gradients import fault_tolerance_gradient
from ftcontrol.core.kinematics import ArmKinematics, load_model
from conftest import ROOT

MODELS = ROOT / "models"
FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------- helpers
_KIN_CACHE: dict[tuple[str, str], ArmKinematics] = {}


def kinematics(model: str, task: str) -> ArmKinematics:
    key = (model, task)
    if key not in _KIN_CACHE:
        _KIN_CACHE[key] = ArmKinematics(load_model(MODELS / model), "ee", task)
    return _KIN_CACHE[key]


def random_q(kin: ArmKinematics, rng: np.random.Generator, margin: float = 0.3) -> FloatArray:
    lo = np.where(np.isfinite(kin.range[:, 0]), kin.range[:, 0], -math.pi) + margin
    hi = np.where(np.isfinite(kin.range[:, 1]), kin.range[:, 1], math.pi) - margin
    return rng.uniform(lo, hi)


def gram_det(J: FloatArray) -> float:
    return float(np.linalg.det(J @ J.T))


def brute_r(J: FloatArray) -> FloatArray:
    """r_i = w(iJ) / w(J) from determinants of the column-deleted Jacobians."""
    n = J.shape[1]
    w2 = gram_det(J)
    return np.array([math.sqrt(max(gram_det(np.delete(J, i, axis=1)), 0.0) / w2) for i in range(n)])


def brute_r2_pairs(J: FloatArray) -> FloatArray:
    """r_ij^2 = det(FJ FJ^T) / det(J J^T) for every pair i < j (triu order)."""
    n = J.shape[1]
    w2 = gram_det(J)
    return np.array([gram_det(np.delete(J, [i, j], axis=1)) / w2 for i, j in itertools.combinations(range(n), 2)])


def jac_at(kin: ArmKinematics, q: FloatArray) -> FloatArray:
    return kin.evaluate(q, hessian=False).J


def make_data(kin: ArmKinematics, q: FloatArray) -> mujoco.MjData:
    d = mujoco.MjData(kin.model)
    d.qpos[:] = kin.model.qpos0
    kin.set_q(d, q)
    return d


def current_pose(kin: ArmKinematics, d: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
    pos, R = kin.site_pose(d)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    return pos, quat


def hold_step(ctrl: FaultTolerantController, d: mujoco.MjData):  # type: ignore[no-untyped-def]
    pos, quat = current_pose(ctrl.kinematics, d)
    z = np.zeros(3)
    return ctrl.step(d, pos, quat, z, z)


def cfg(**kw: object) -> ControllerConfig:
    kw.setdefault("floor_avoidance", False)
    return ControllerConfig(**kw)  # type: ignore[arg-type]


def pinv(J: FloatArray) -> FloatArray:
    return np.linalg.pinv(J)


# ---------------------------------------------------------------------- pair gradients
@pytest.mark.parametrize("model,task", [("planar4r.xml", "planar-xy"), ("kuka_iiwa14.xml", "position")])
def test_pair_gradients_match_finite_differences(model: str, task: str) -> None:
    kin = kinematics(model, task)
    rng = np.random.default_rng(7)
    eps = 1e-6
    for _ in range(3):
        q = random_q(kin, rng)
        st = kin.evaluate(q)
        grad = fault_tolerance_gradient(st.J, st.H)
        phi, dphi, pairs = pair_gradients(grad, st.H)
        assert pairs == list(itertools.combinations(range(kin.n), 2))
        np.testing.assert_allclose(phi, brute_r2_pairs(st.J), atol=1e-10)
        fd = np.zeros_like(dphi)
        for k in range(kin.n):
            dq = np.zeros(kin.n)
            dq[k] = eps
            fd[:, k] = (brute_r2_pairs(jac_at(kin, q + dq)) - brute_r2_pairs(jac_at(kin, q - dq))) / (2 * eps)
        np.testing.assert_allclose(dphi, fd, atol=1e-6, rtol=1e-5)


# ---------------------------------------------------------------------- build_control_problem
def _task_setup(seed: int = 3, task: str = "pose") -> tuple[FloatArray, FloatArray, FloatArray]:
    kin = kinematics("kuka_iiwa14.xml", task)
    rng = np.random.default_rng(seed)
    J = jac_at(kin, random_q(kin, rng))
    v = rng.normal(0.0, 0.1, size=J.shape[0])
    c = rng.normal(0.0, 0.3, size=J.shape[1])
    return J, v, c


def test_build_control_problem_is_pure_and_inspectable() -> None:
    J, v, c = _task_setup()
    m, n = J.shape
    lb, ub = -10 * np.ones(n), 10 * np.ones(n)
    args = (J.copy(), v.copy(), lb.copy(), ub.copy())
    terms = StrategyTerms(c.copy())
    p1 = build_control_problem(*args, terms, 0.01)
    p2 = build_control_problem(*args, terms, 0.01)
    # inputs untouched, identical outputs
    for a, b in zip(args, (J, v, lb, ub)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(terms.linear, c)
    for name in ("P", "q", "A", "b", "lb", "ub"):
        np.testing.assert_array_equal(getattr(p1, name), getattr(p2, name))
    assert p1.kind == "task" and p1.n_qdot == n
    assert p1.P.shape == (n, n) and p1.q.shape == (n,)
    assert p1.A is not None and p1.A.shape == (m, n) and p1.b is not None and p1.b.shape == (m,)
    assert p1.G is None and p1.h is None
    # epigraph variant: one extra variable t and one row per phi
    phi = np.array([0.3, 0.5, 0.4])
    gphi = np.ones((3, n))
    pe = build_control_problem(J, v, lb, ub, StrategyTerms(np.zeros(n), phi, gphi, 2.0), 0.01)
    assert pe.P.shape == (n + 1, n + 1) and pe.q.shape == (n + 1,)
    assert pe.G is not None and pe.G.shape == (3, n + 1) and pe.A is not None and pe.A.shape == (m, n + 1)
    assert pe.lb.shape == (n + 1,) and pe.n_qdot == n
    # extra inequalities are stacked (with a zero column for t)
    G_lim, h_lim = np.ones((2, n)), np.array([1.0, 2.0])
    pg = build_control_problem(J, v, lb, ub, StrategyTerms(np.zeros(n), phi, gphi, 2.0), 0.01, G_lim, h_lim)
    assert pg.G is not None and pg.G.shape == (5, n + 1)
    np.testing.assert_array_equal(pg.G[3:, n], 0.0)


def test_task_qp_solution_closed_form_and_solver_agreement() -> None:
    J, v, c = _task_setup()
    n = J.shape[1]
    lb, ub = -10 * np.ones(n), 10 * np.ones(n)
    Jp = pinv(J)
    P = np.eye(n) - Jp @ J
    x_without = {}
    x_with = {}
    for solver in ("daqp", "osqp"):
        x0 = solve_control_problem(build_control_problem(J, v, lb, ub, StrategyTerms(np.zeros(n)), 0.01), solver)
        x1 = solve_control_problem(build_control_problem(J, v, lb, ub, StrategyTerms(c), 0.01), solver)
        assert x0 is not None and x1 is not None
        x_without[solver], x_with[solver] = x0, x1
        # the task equality holds
        np.testing.assert_allclose(J @ x0, v, atol=1e-7)
        np.testing.assert_allclose(J @ x1, v, atol=1e-7)
        # bounds inactive: min-norm solution = J^+ v; with c: J^+ v - P c (Lagrange)
        np.testing.assert_allclose(x0, Jp @ v, atol=1e-6)
        np.testing.assert_allclose(x1, Jp @ v - P @ c, atol=1e-6)
        # strict priority: the secondary term changes only the null-space component
        np.testing.assert_allclose((np.eye(n) - P) @ (x1 - x0), 0.0, atol=1e-6)
        np.testing.assert_allclose((np.eye(n) - P) @ x1, Jp @ v, atol=1e-6)
    np.testing.assert_allclose(x_without["daqp"], x_without["osqp"], atol=1e-5)
    np.testing.assert_allclose(x_with["daqp"], x_with["osqp"], atol=1e-5)


def test_task_qp_with_active_bounds_respects_them() -> None:
    J, v, c = _task_setup(task="position")  # four degrees of redundancy: room for two active bounds
    n = J.shape[1]
    x_free = pinv(J) @ v - (np.eye(n) - pinv(J) @ J) @ c
    # tighten the bounds of the two largest components below the free solution
    order = np.argsort(-np.abs(x_free))
    lb, ub = -10 * np.ones(n), 10 * np.ones(n)
    for i in order[:2]:
        if x_free[i] > 0:
            ub[i] = 0.8 * x_free[i]
        else:
            lb[i] = 0.8 * x_free[i]
    sols = {}
    for solver in ("daqp", "osqp"):
        x = solve_control_problem(build_control_problem(J, v, lb, ub, StrategyTerms(c), 0.01), solver)
        assert x is not None
        assert np.all(x >= lb - 1e-7) and np.all(x <= ub + 1e-7)
        np.testing.assert_allclose(J @ x, v, atol=1e-6)
        sols[solver] = x
    np.testing.assert_allclose(sols["daqp"], sols["osqp"], atol=1e-5)
    # KKT by brute force: among all feasible solutions x = x_p + N z, the QP value is minimal;
    # check against random feasible perturbations in the null space
    x = sols["daqp"]
    N = np.linalg.svd(J)[2][J.shape[0]:].T
    f = lambda y: 0.5 * y @ y + c @ y  # noqa: E731
    rng = np.random.default_rng(0)
    for _ in range(200):
        y = x + N @ rng.normal(0, 1e-3, size=N.shape[1])
        if np.all(y >= lb) and np.all(y <= ub):
            assert f(y) >= f(x) - 1e-10


# ---------------------------------------------------------------------- slack fallback
def _box_lsq_brute_force(M: FloatArray, g: FloatArray, lb: FloatArray, ub: FloatArray) -> FloatArray:
    """argmin 1/2 x^T M x + g^T x over the box by enumerating every active set."""
    n = g.size
    best, best_x = math.inf, None
    for pattern in itertools.product((-1, 0, 1), repeat=n):
        x = np.zeros(n)
        fixed = np.array([p != 0 for p in pattern])
        x[fixed] = [lb[i] if p < 0 else ub[i] for i, p in enumerate(pattern) if p != 0]
        free = ~fixed
        if free.any():
            rhs = -(g[free] + M[np.ix_(free, fixed)] @ x[fixed])
            x[free] = np.linalg.solve(M[np.ix_(free, free)], rhs)
        if np.all(x >= lb - 1e-12) and np.all(x <= ub + 1e-12):
            val = 0.5 * x @ M @ x + g @ x
            if val < best:
                best, best_x = val, x
    assert best_x is not None
    return best_x


def test_slack_problem_matches_least_squares() -> None:
    kin = kinematics("planar4r.xml", "planar-xy")
    rng = np.random.default_rng(11)
    J = jac_at(kin, random_q(kin, rng))
    v = np.array([0.4, -0.3])
    n = J.shape[1]
    rho, lam = 1e4, 1e-3
    # bounds inactive: the unconstrained damped least squares
    big = 100 * np.ones(n)
    x_ls = np.linalg.solve(rho * J.T @ J + lam * np.eye(n), rho * J.T @ v)
    prob = build_slack_problem(J, v, -big, big, rho, lam)
    assert prob.kind == "slack" and prob.A is None
    obj = lambda y: 0.5 * rho * float(np.sum((J @ y - v) ** 2)) + 0.5 * lam * float(y @ y)  # noqa: E731
    x = solve_control_problem(prob, "daqp")
    assert x is not None
    np.testing.assert_allclose(x, x_ls, atol=1e-6)
    # OSQP (first order, tolerance-based) pins down the task-space part and the optimal
    # value, but not the null-space part, along which the cost has curvature lambda = 1e-3 only
    x = solve_control_problem(prob, "osqp")
    assert x is not None
    np.testing.assert_allclose(J @ x, J @ x_ls, atol=1e-5)
    assert obj(x) <= obj(x_ls) + 1e-4
    # bounds active: brute-force enumeration of active sets
    lb, ub = -0.05 * np.ones(n), 0.05 * np.ones(n)
    x_bf = _box_lsq_brute_force(rho * J.T @ J + lam * np.eye(n), -rho * J.T @ v, lb, ub)
    for solver in ("daqp", "osqp"):
        x = solve_control_problem(build_slack_problem(J, v, lb, ub, rho, lam), solver)
        assert x is not None
        assert np.all(x >= lb - 1e-7) and np.all(x <= ub + 1e-7)
        if solver == "daqp":
            np.testing.assert_allclose(x, x_bf, atol=1e-6)
        assert obj(x) <= obj(x_bf) + 1e-4


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_infeasible_task_falls_back_to_slack_within_bounds(solver: str) -> None:
    kin = kinematics("kuka_iiwa14.xml", "pose")
    rng = np.random.default_rng(5)
    q = random_q(kin, rng)
    d = make_data(kin, q)
    vmax = np.full(kin.n, 1e-3)
    ctrl = FaultTolerantController(kin, cfg(solver=solver), vmax)
    pos, quat = current_pose(kin, d)
    z = np.zeros(3)
    out = ctrl.step(d, pos + np.array([0.2, 0.0, 0.0]), quat, z, z)  # 20 cm away, 1 mrad/s allowed
    assert out.slack is True
    assert ctrl.slack_solves == 1
    assert np.all(np.abs(out.qdot) <= vmax + 1e-9)
    assert np.all(np.isfinite(out.qdot))
    # the fallback still moves towards the target (least squares, not zero)
    Jv = kin.spatial_jacobian(d)[:3]
    assert float((Jv @ out.qdot) @ np.array([1.0, 0.0, 0.0])) > 0


def test_too_few_joints_never_raises() -> None:
    kin = kinematics("planar3r.xml", "planar-xy")
    d = make_data(kin, np.array([0.1, 1.0, -0.5]))
    ctrl = FaultTolerantController(kin, cfg(), np.full(3, 1.5))
    ctrl.mark_locked(0)
    ctrl.mark_locked(1)  # one joint left for a 2-D task
    pos, quat = current_pose(kin, d)
    z = np.zeros(3)
    out = ctrl.step(d, pos + np.array([0.3, 0.3, 0.0]), quat, z, z)
    assert out.slack is True
    assert out.qdot[0] == 0.0 and out.qdot[1] == 0.0
    assert abs(out.qdot[2]) <= 1.5 + 1e-9


# ---------------------------------------------------------------------- strategies climb their measures
def _targeted_measure(name: str, J: FloatArray, protect: FloatArray, weights: FloatArray, beta: float) -> float:
    """Each strategy's objective by brute force (determinants), over protected joints."""
    r = brute_r(J)[protect]
    if name == "manipulability":
        return math.log(math.sqrt(gram_det(J)))
    if name in ("relative-gradient", "relative-maximin"):
        return float(r.min())
    if name == "relative-softmin":
        return float(-np.log(np.sum(np.exp(-beta * r))) / beta)
    if name == "reduced-maximin":
        return float((r * math.sqrt(gram_det(J))).min())
    if name == "weighted-min":
        return float((weights[protect] * r).min())
    if name == "weighted-sum":
        return float(weights[protect] @ r)
    if name == "pairwise-maximin":
        n = J.shape[1]
        keep = [bool(protect[i] and protect[j]) for i, j in itertools.combinations(range(n), 2)]
        return float(brute_r2_pairs(J)[keep].min())
    raise AssertionError(name)


@pytest.mark.parametrize("strategy", [s for s in STRATEGIES if s not in ("min-norm", "ft-limits", "ft-plan")])
@pytest.mark.parametrize("model,task", [("planar4r.xml", "planar-xy"), ("kuka_iiwa14.xml", "position")])
def test_strategy_step_climbs_its_measure(strategy: str, model: str, task: str) -> None:
    kin = kinematics(model, task)
    weights = np.linspace(0.8, 1.2, kin.n)
    config = cfg(strategy=strategy, weights=tuple(weights))
    rng = np.random.default_rng(zlib.crc32(f"{strategy}/{model}".encode()))
    protect = np.ones(kin.n, dtype=bool)
    ctrl = FaultTolerantController(kin, config, np.full(kin.n, 2.0))
    protect[list(ctrl.structural)] = False
    h = config.dt * 0.1  # a small kinematic step along the commanded velocity
    moved = 0
    for _ in range(3):
        q = random_q(kin, rng)
        d = make_data(kin, q)
        out = hold_step(ctrl, d)
        assert not out.slack
        J0 = jac_at(kin, q)
        # zero task velocity: the command is pure self-motion
        np.testing.assert_allclose(J0 @ out.qdot, 0.0, atol=1e-7)
        before = _targeted_measure(strategy, J0, protect, weights, config.softmin_beta)
        after = _targeted_measure(strategy, jac_at(kin, q + h * out.qdot), protect, weights, config.softmin_beta)
        assert after >= before - 1e-9, (strategy, before, after)
        moved += int(np.linalg.norm(out.qdot) > 1e-6)
    assert moved >= 1  # the strategy actually did something


def test_min_norm_zero_task_velocity_gives_zero() -> None:
    kin = kinematics("kuka_iiwa14.xml", "pose")
    rng = np.random.default_rng(1)
    ctrl = FaultTolerantController(kin, cfg(strategy="min-norm"), np.full(kin.n, 1.5))
    for _ in range(3):
        out = hold_step(ctrl, make_data(kin, random_q(kin, rng)))
        assert not out.slack
        np.testing.assert_allclose(out.qdot, 0.0, atol=1e-9)


def test_step_measures_match_brute_force() -> None:
    kin = kinematics("planar4r.xml", "planar-xy")
    q = random_q(kin, np.random.default_rng(2))
    out = hold_step(FaultTolerantController(kin, cfg(), np.full(kin.n, 1.5)), make_data(kin, q))
    J = jac_at(kin, q)
    np.testing.assert_allclose(out.r, brute_r(J), atol=1e-9)
    assert out.min_r == pytest.approx(float(brute_r(J).min()), abs=1e-9)
    assert out.pos_err == pytest.approx(0.0, abs=1e-12)


def test_epigraph_qp_context_is_consistent() -> None:
    """The relative-maximin QP rows are r_i + dt g_i.qdot >= t with g_i = FD gradient of r_i."""
    kin = kinematics("planar4r.xml", "planar-xy")
    q = random_q(kin, np.random.default_rng(4))
    st = kin.evaluate(q)
    grad = fault_tolerance_gradient(st.J, st.H)
    ctx = ControlState.of_gradient(grad, st.J, st.H, dt=0.01, gain=5.0, beta=20.0)
    terms = make_strategy("relative-maximin").qp_terms(ctx)
    assert terms.epigraph_phi is not None and terms.epigraph_grad is not None
    np.testing.assert_allclose(terms.epigraph_phi, brute_r(st.J), atol=1e-9)
    eps = 1e-6
    fd = np.zeros((kin.n, kin.n))
    for k in range(kin.n):
        dq = np.zeros(kin.n)
        dq[k] = eps
        fd[:, k] = (brute_r(jac_at(kin, q + dq)) - brute_r(jac_at(kin, q - dq))) / (2 * eps)
    np.testing.assert_allclose(terms.epigraph_grad, fd, atol=1e-6)


# ---------------------------------------------------------------------- locked joints
@pytest.mark.parametrize("strategy", ["relative-maximin", "min-norm", "pairwise-maximin"])
def test_locked_joint_gets_zero_command(strategy: str) -> None:
    kin = kinematics("kuka_iiwa14.xml", "position")
    rng = np.random.default_rng(9)
    q = random_q(kin, rng)
    d = make_data(kin, q)
    ctrl = FaultTolerantController(kin, cfg(strategy=strategy), np.full(kin.n, 1.5))
    pos, quat = current_pose(kin, d)
    z = np.zeros(3)
    target = pos + np.array([0.05, -0.03, 0.02])
    out0 = ctrl.step(d, target, quat, z, z)
    assert out0.qdot[2] != 0.0 and np.all(np.isfinite(out0.r))
    ctrl.mark_locked(2)
    out = ctrl.step(d, target, quat, z, z)
    assert out.qdot[2] == 0.0
    assert math.isnan(out.r[2])
    assert np.all(np.isfinite(np.delete(out.r, 2)))
    # the r of the remaining joints is that of the column-deleted Jacobian
    J = np.delete(jac_at(kin, q), 2, axis=1)
    np.testing.assert_allclose(np.delete(out.r, 2), brute_r(J), atol=1e-9)
    # it still tracks the task with the six joints left
    Jv = kin.spatial_jacobian(d)[:3]
    np.testing.assert_allclose(Jv @ out.qdot, Jv @ out0.qdot, atol=1e-6)
    ctrl.mark_locked(5)
    out2 = ctrl.step(d, target, quat, z, z)
    assert out2.qdot[2] == 0.0 and out2.qdot[5] == 0.0
    assert math.isnan(out2.r[2]) and math.isnan(out2.r[5])


# ---------------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "kwargs",
    [
        {"strategy": "fastest"},
        {"solver": "cvxopt-ish"},
        {"gain": -1.0},
        {"position_gain": -0.5},
        {"orientation_gain": -2.0},
        {"rate": 0.0},
        {"rate": float("nan")},
        {"limit_gain": 1.5},
        {"weights": (1.0, -1.0, 1.0)},
    ],
)
def test_bad_config_raises_input_error(kwargs: dict[str, object]) -> None:
    with pytest.raises(InputError):
        ControllerConfig(**kwargs)  # type: ignore[arg-type]


def test_bad_controller_arguments_raise_input_error() -> None:
    kin = kinematics("planar3r.xml", "planar-xy")
    with pytest.raises(InputError, match="strategy"):
        make_strategy("nope")
    with pytest.raises(InputError):
        FaultTolerantController(kin, cfg(), np.array([1.0, -1.0, 1.0]))
    with pytest.raises(InputError):
        FaultTolerantController(kin, cfg(), np.ones(2))
    with pytest.raises(InputError):
        FaultTolerantController(kin, cfg(weights=(1.0, 1.0)), np.ones(3))


def test_warm_osqp_matches_daqp_and_stays_warm() -> None:
    """The persistent OSQP solver gives the daqp solution step after step, and a sequence
    of problems of one shape costs a single setup (the solver is kept warm)."""
    kin = kinematics("kuka_iiwa14.xml", "pose")
    rng = np.random.default_rng(11)
    q = random_q(kin, rng)
    warm = WarmOSQP()
    strategy = make_strategy("relative-maximin")
    vmax = np.full(kin.n, 1.5)
    for step in range(20):
        st = kin.evaluate(q)
        assert st.H is not None
        g = fault_tolerance_gradient(st.J, st.H)
        ctx = ControlState.of_gradient(g, st.J, st.H, dt=0.01, gain=5.0, beta=20.0, speed=0.5)
        v = rng.normal(scale=0.05, size=kin.m)
        prob = build_control_problem(st.J, v, -vmax, vmax, strategy.qp_terms(ctx), 0.01)
        x_osqp = warm.solve(prob)
        x_daqp = solve_control_problem(prob, "daqp")
        assert x_osqp is not None and x_daqp is not None
        assert np.allclose(x_osqp, x_daqp, atol=1e-5), step
        q = q + 0.01 * x_daqp[: kin.n]
    assert warm.setups == 1


@pytest.mark.parametrize("model, task", [("planar4r.xml", "planar-xy"), ("kuka_iiwa14.xml", "position")])
def test_pair_relative_gradients_match_finite_differences(model: str, task: str) -> None:
    """r_ij and its gradient against brute force: r_ij = sqrt(det(FJ FJ^T) / det(J J^T))
    with the two columns deleted, differentiated by central differences."""
    from ftcontrol.control import pair_relative_gradients

    kin = kinematics(model, task)
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(3):
        q = random_q(kin, rng)
        st = kin.evaluate(q)
        assert st.H is not None
        r, dr, pairs = pair_relative_gradients(fault_tolerance_gradient(st.J, st.H), st.H)
        brute = np.sqrt(brute_r2_pairs(jac_at(kin, q)))
        assert np.allclose(r, brute, atol=1e-9)
        fd = np.zeros_like(dr)
        for k in range(kin.n):
            e = np.zeros(kin.n)
            e[k] = h
            fd[:, k] = (np.sqrt(brute_r2_pairs(jac_at(kin, q + e))) - np.sqrt(brute_r2_pairs(jac_at(kin, q - e)))) / (2 * h)
        ok = brute > 1e-3  # differentiable away from r_ij = 0
        assert np.allclose(dr[ok], fd[ok], atol=1e-5), np.abs(dr[ok] - fd[ok]).max()
        assert len(pairs) == kin.n * (kin.n - 1) // 2


def test_pair_relative_subgradient_leaves_zero() -> None:
    """At the iiwa's planar home pose the in-plane pair (j2, j4) has r_24 = 0 under a
    position task; the subgradient is nonzero and a small step along it makes r_24 grow
    like its norm (brute force), whereas the gradient of r_24^2 vanishes."""
    from ftcontrol.control import pair_relative_gradients

    kin = kinematics("kuka_iiwa14.xml", "position")
    q = np.array([0.0, 0.5, 0.0, -1.5, 0.0, 1.1, 0.0])
    st = kin.evaluate(q)
    assert st.H is not None
    g = fault_tolerance_gradient(st.J, st.H)
    r, dr, pairs = pair_relative_gradients(g, st.H)
    p = pairs.index((1, 3))
    assert r[p] < 1e-9
    _, dphi2, _ = pair_gradients(g, st.H)
    assert np.linalg.norm(dphi2[p]) < 1e-9
    speed = float(np.linalg.norm(dr[p]))
    assert speed > 1e-3
    h = 1e-6
    grown = float(np.sqrt(brute_r2_pairs(jac_at(kin, q + h * dr[p] / speed)))[p]) / h
    assert grown == pytest.approx(speed, rel=1e-3)
