"""The fused control step (ftcontrol.control.fused) against the controller's general step
and the plain numpy reference controller: same measures (1e-12), same QP solution (solver
tolerance), DAQP given the same arrays as ``solve_daqp(build_control_problem(...))``, and the
general step taking over where the fused one does not apply."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import MODELS

from ftcontrol.control import ControllerConfig, FaultTolerantController
from ftcontrol.control.fused import FusedStep, daqp_arrays
from ftcontrol.control.problem import build_control_problem
from ftcontrol.control.solvers import daqp_inputs
from ftcontrol.core import fast
from ftcontrol.core.kinematics import ArmKinematics, load_model

pytestmark = pytest.mark.skipif(not fast.AVAILABLE, reason="numba not installed")

FUSED = ("relative-maximin", "weighted-min", "min-norm")


def _ctrl(strategy: str, task: str = "pose", reference: bool = False, **cfg: object) -> FaultTolerantController:
    model = load_model(MODELS / "kuka_iiwa14.xml")
    kin = ArmKinematics(model, "ee", task)
    if strategy == "weighted-min":
        cfg.setdefault("weights", [1.0, 0.7, 1.3, 1.0, 0.9, 1.1, 1.2])
    return FaultTolerantController(kin, ControllerConfig(strategy=strategy, **cfg), np.full(kin.n, 1.5), reference=reference)


def _cases(kin: ArmKinematics, seed: int, count: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(kin.model)
    for _ in range(count):
        kin.set_q(d, rng.uniform(-1.5, 1.5, kin.n))
        pos, R = kin.site_pose(d)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, R.reshape(-1))
        yield d, pos + rng.normal(0, 0.002, 3), quat, rng.normal(0, 0.005, 3), rng.normal(0, 0.005, 3)


@pytest.mark.parametrize("strategy", FUSED)
@pytest.mark.parametrize("task", ["pose", "position"])
@pytest.mark.parametrize("floor", [True, False])
def test_fused_equals_general_and_reference(strategy: str, task: str, floor: bool) -> None:
    ctrl = _ctrl(strategy, task, floor_avoidance=floor)
    ref = _ctrl(strategy, task, reference=True, floor_avoidance=floor)
    assert ctrl._fused is not None and ref._fused is None
    fused_steps = 0
    for k, (d, tp, tq, tv, tw) in enumerate(_cases(ctrl.kinematics, 3, 30)):
        fused = ctrl._fused.step(d, tp, tq, tv, tw)
        general = ctrl.general_step(d, tp, tq, tv, tw)
        plain = ref.step(d, tp, tq, tv, tw)
        if fused is None:  # near the floor or no tracking solution: the general step decides
            assert general.slack or (floor and ctrl.limits[1].near(d))
            continue
        fused_steps += 1
        for other in (general, plain):
            assert other.slack is False
            scale = 1.0 + float(np.abs(other.qdot).max())
            assert float(np.abs(fused.qdot - other.qdot).max()) <= 1e-7 * scale
            np.testing.assert_allclose(fused.r, other.r, rtol=0, atol=1e-12)
            assert fused.measures.rank == other.measures.rank
            assert abs(fused.measures.w - other.measures.w) <= 1e-12 * other.measures.w
            assert abs(fused.min_r - other.min_r) <= 1e-12
            assert fused.pos_err == pytest.approx(other.pos_err, rel=1e-12, abs=1e-15)
            if task == "pose":
                assert fused.ori_err == pytest.approx(other.ori_err, rel=1e-12, abs=1e-15)
            else:
                assert np.isnan(fused.ori_err)
        if k == 15:  # after a failure the fused step follows the working set
            for c in (ctrl, ref):
                c.mark_locked(5)
    assert fused_steps >= (6 if floor else 12)  # random poses are often near the floor or infeasible


@pytest.mark.parametrize("strategy", FUSED)
def test_daqp_arrays_equal_the_built_problem(strategy: str) -> None:
    """The arrays DAQP gets from the fused kernels are those of the general step's problem."""
    ctrl = _ctrl(strategy)
    kin, cfg = ctrl.kinematics, ctrl.config
    for d, tp, tq, tv, tw in _cases(kin, 9, 15):
        J, ft, terms = ctrl._measures_and_terms(kin.spatial_jacobian(d))
        v, _, _ = ctrl.desired_task_velocity(d.site_xpos[kin.site_id], _quat(d, kin), tp, tq, tv, tw)
        box = ctrl.limits[0].compute_constraint(d, cfg.dt)
        want = daqp_inputs(build_control_problem(J, v, box.lb, box.ub, terms, cfg.dt))
        fs = ctrl._fused
        grad = fast.FastGradient(J, fast.task_jacobian_hessian(kin.spatial_jacobian(d), kin._rows, kin._row_scale, kin._ancestor)[1])
        got = daqp_arrays(J, v, box.lb, box.ub, ft.r, grad.dr if fs._need_dr else np.zeros((kin.n, kin.n)), fs._a, fs._prot, cfg.gain, cfg.secondary_speed, cfg.dt)
        for a, b in zip(got, want):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)  # the speed cap: a norm summed in another order
        np.testing.assert_array_equal(got[2], want[2])
        np.testing.assert_array_equal(got[5], want[5])


def _quat(d: mujoco.MjData, kin: ArmKinematics) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, d.site_xmat[kin.site_id])
    return q


def test_general_step_near_the_floor() -> None:
    """Near the floor the fused step hands over (the floor rows come from mink)."""
    ctrl = _ctrl("relative-maximin")
    kin = ctrl.kinematics
    d = mujoco.MjData(kin.model)
    kin.set_q(d, np.array([0.0, 1.9, 0.0, 0.9, 0.0, 0.5, 0.0]))  # reaching down to the floor
    assert ctrl.limits[1].near(d)
    pos, _ = kin.site_pose(d)
    z = np.zeros(3)
    assert ctrl._fused.step(d, pos, _quat(d, kin), z, z) is None
    out = ctrl.step(d, pos, _quat(d, kin), z, z)
    ref = _ctrl("relative-maximin", reference=True).step(d, pos, _quat(d, kin), z, z)
    assert float(np.abs(out.qdot - ref.qdot).max()) <= 1e-7 * (1.0 + float(np.abs(ref.qdot).max()))


@pytest.mark.parametrize(("strategy", "cfg"), [
    ("relative-maximin", {"solver": "osqp"}), ("pairwise-maximin", {}), ("manipulability", {}), ("relative-softmin", {}),
])
def test_not_covered_configurations_use_the_general_step(strategy: str, cfg: dict[str, object]) -> None:
    assert _ctrl(strategy, "position", **cfg)._fused is None


def test_extra_limits_use_the_general_step() -> None:
    model = load_model(MODELS / "kuka_iiwa14.xml")
    kin = ArmKinematics(model, "ee", "pose")
    from ftcontrol.control.limits import JointBoxLimit

    extra = JointBoxLimit(kin, np.full(kin.n, 0.5), 1.0)
    ctrl = FaultTolerantController(kin, ControllerConfig(strategy="relative-maximin"), np.full(kin.n, 1.5), extra_limits=[extra])
    assert ctrl._fused is None
    assert FusedStep.for_controller(_ctrl("relative-maximin")) is not None
