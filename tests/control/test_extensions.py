"""A user's own strategy and limit just work, through the public API: the strategy's hook
sees a state, is called at every step and changes the motion; limits are registered like
strategies, declared in a scenario or given to ``run_scenario``, and hold; a controller's
limits cannot change behind its back; ``ft-limits`` honours ``ft_secondary`` when the start is
optimised. Each test fails on the code before the state/plan rework (the hook was skipped
without ``uses_gradient``; ``[[limits]]`` and ``run_scenario(limits=...)`` did not exist;
appending to ``controller.limits`` was ignored on the fused path)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from conftest import MODELS

import ftcontrol
from ftcontrol.control import (
    ControllerConfig,
    ControlOutput,
    ControlState,
    FaultTolerantController,
    StrategyTerms,
    ascent_terms,
)
from ftcontrol.control.limits import JointVelocityLimit, LimitConstraint, LimitContext, WorkingJoints, register_limit
from ftcontrol.core.kinematics import ArmKinematics, load_model
from ftcontrol.errors import InputError, ScenarioError
from ftcontrol.resources import shipped_scenario
from ftcontrol.sim.scenario import Scenario, scenario_from_dict


@ftcontrol.register_strategy
class ClimbR1(ftcontrol.Strategy):
    """Gradient ascent on r_1 alone (a user strategy: no flag, just the hook)."""

    name = "test-climb-r1"
    calls = 0

    def qp_terms(self, state: ControlState) -> StrategyTerms:
        type(self).calls += 1
        return ascent_terms(state, state.grad.dr[0])  # reading the gradient is what computes it


def _scenario(name: str, **changes: Any) -> Scenario:
    path = shipped_scenario(name)
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    data.update(changes)
    return scenario_from_dict(data, str(path))


def test_a_user_strategy_changes_the_motion() -> None:
    """On planar3r_hold, climbing r_1 alone ends with a higher r_1 than min-norm (which does not
    move), and its hook ran at every control step."""
    sc = ftcontrol.load_scenario(shipped_scenario("planar3r_hold"))
    ClimbR1.calls = 0
    climb = ftcontrol.run_scenario(sc, strategy="test-climb-r1", log=False)
    steps = climb.record.size
    assert ClimbR1.calls == steps
    still = ftcontrol.run_scenario(sc, strategy="min-norm", log=False)
    r1_climb, r1_still = float(climb.record.r[-1, 0]), float(still.record.r[-1, 0])
    assert r1_climb > r1_still + 0.05, (r1_climb, r1_still)
    assert float(climb.record.r[-1, 0]) > float(climb.record.r[0, 0]) + 0.05  # it climbed r_1 itself
    assert climb.summary["task_completed"] and still.summary["task_completed"]


def _hold(kin: ArmKinematics, d: mujoco.MjData, ctrl: FaultTolerantController) -> ControlOutput:
    pos, R = kin.site_pose(d)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    return ctrl.step(d, pos, quat, np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("reference", [False, True])
def test_the_hessian_is_computed_only_when_asked_for(reference: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """A hook that reads only the measures costs no Hessian; one that reads ``state.grad.dr``
    gets it, and the state carries q, the working joints, the Jacobian, time and failures."""
    kin = ArmKinematics(load_model(MODELS / "kuka_iiwa14.xml"), "ee", "position")
    seen: list[ControlState] = []

    class Look(ftcontrol.Strategy):
        name = "test-look"
        grad = False

        def qp_terms(self, state: ControlState) -> StrategyTerms:
            seen.append(state)
            if self.grad:
                state.grad.dr  # noqa: B018
            return StrategyTerms(np.zeros(state.n))

    counts = {"H": 0}
    from ftcontrol.core import fast

    real_fast, real_ref = fast.task_jacobian_hessian, ArmKinematics.task_hessian

    def count_fast(*a: Any) -> Any:
        counts["H"] += 1
        return real_fast(*a)

    def count_ref(self: ArmKinematics, J6: Any) -> Any:
        counts["H"] += 1
        return real_ref(self, J6)

    monkeypatch.setattr(fast, "task_jacobian_hessian", count_fast)
    monkeypatch.setattr(ArmKinematics, "task_hessian", count_ref)
    d = mujoco.MjData(kin.model)
    q = np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1])
    kin.set_q(d, q)
    look = Look()
    ctrl = FaultTolerantController(kin, ControllerConfig(), np.full(7, 1.5), objectives=[look], reference=reference)
    _hold(kin, d, ctrl)
    assert counts["H"] == 0 and len(seen) == 1
    st = seen[0]
    np.testing.assert_array_equal(st.q, q)
    np.testing.assert_array_equal(st.working, np.arange(7))
    np.testing.assert_allclose(st.jacobian, kin.evaluate(q, hessian=False).J, atol=1e-12)
    assert st.failed == () and st.measures.rank == 3
    look.grad = True
    ctrl.mark_locked(2)
    _hold(kin, d, ctrl)
    assert counts["H"] == 1 and seen[-1].failed == (2,) and seen[-1].n == 6


def test_a_joint_velocity_cap_holds_in_the_scenario_and_the_physics() -> None:
    """``[[limits]] type = "joint-velocity", max = 0.05``: every command within 0.05 rad/s, and
    the physics' joint speeds (``max_joint_speed``) within it too, where the uncapped run
    self-moves at up to 0.56 rad/s. The tolerance, 1e-4 relative, is what the servo does not
    compensate (the model's joint damping, the inertia frozen over a control period): measured
    3.3e-6 (0.0500002 rad/s on j3). The old servo, its reference a substep ahead of the state
    the force acted on, reached 0.0542 rad/s in the first control period."""
    free = ftcontrol.run_scenario(_scenario("planar3r_hold"), log=False)
    capped = ftcontrol.run_scenario(_scenario("planar3r_hold", limits=[{"type": "joint-velocity", "max": 0.05}]), log=False)
    assert max(free.summary["max_joint_speed"]) > 0.3
    assert float(np.abs(capped.record.qdot_cmd).max()) <= 0.05 + 1e-9
    speeds = capped.summary["max_joint_speed"]
    assert len(speeds) == 3 and max(speeds) <= 0.05 * (1 + 1e-4)
    assert capped.summary["task_completed"]


def test_run_scenario_takes_limits_too() -> None:
    """A declaration or a limit object given to ``run_scenario``, on some joints only."""
    sc = _scenario("planar3r_hold")
    res = ftcontrol.run_scenario(sc, log=False, limits=[{"type": "joint-velocity", "joints": ["j3"], "max": 0.02}])
    assert float(np.abs(res.record.qdot_cmd[:, 2]).max()) <= 0.02 + 1e-9
    assert float(np.abs(res.record.qdot_cmd[:, 2]).max()) >= 0.02 - 1e-9  # the cap is what binds
    kin = res.simulation.kinematics
    res2 = ftcontrol.run_scenario(sc, log=False, limits=[JointVelocityLimit(kin, 0.02, ["j3"])])
    np.testing.assert_array_equal(res2.record.qdot_cmd, res.record.qdot_cmd)


@pytest.mark.parametrize(("limit", "field", "words"), [
    ({"type": "joint-speed", "max": 1.0}, "[[limits]] #1.type", ["joint-velocity", "joint-box", "floor"]),
    ({"type": "joint-velocity", "joints": ["j9"], "max": 1.0}, "[[limits]] #1.joints", ["j9", "j1, j2, j3"]),
    ({"type": "joint-velocity"}, "[[limits]] #1.max", ["missing"]),
    ({"type": "joint-velocity", "max": 1.0, "speed": 2}, "[[limits]] #1.speed", ["unknown key"]),
    ({"type": "joint-box", "joints": ["j1"], "lower": [1.0], "upper": [0.0]}, "[[limits]] #1.lower", ["lower 1 > upper 0"]),
])
def test_bad_limit_declarations_name_the_field(limit: dict[str, Any], field: str, words: list[str]) -> None:
    with pytest.raises(ScenarioError) as info:
        ftcontrol.run_scenario(_scenario("planar3r_hold", limits=[limit]), log=False)
    msg = str(info.value)
    assert info.value.field == field and "\n" not in msg, msg
    for w in words:
        assert w in msg, msg


def test_a_registered_limit_is_declarable_by_name() -> None:
    """A user limit type (here: a speed cap that halves once a joint fails) joins the registry."""
    made: list[Any] = []

    class HalfAfterFailure:
        def __init__(self, kin: ArmKinematics, cap: float) -> None:
            self.kin, self.cap, self.n = kin, cap, kin.n

        def set_working(self, working: WorkingJoints) -> None:
            self.n = working.index.size
            self.scale = 1.0 if self.n == self.kin.n else 0.5

        def compute_constraint(self, data: mujoco.MjData, dt: float) -> LimitConstraint:
            c = np.full(self.n, self.cap * self.scale)
            return LimitConstraint(-c, c)

    def factory(keys: Any, ctx: LimitContext) -> Any:
        made.append(keys)
        return HalfAfterFailure(ctx.kinematics, float(keys["cap"]))

    register_limit("test-half-after-failure", factory)
    sc = _scenario("planar3r_line", limits=[{"type": "test-half-after-failure", "cap": 0.3}])
    res = ftcontrol.run_scenario(sc, log=False)
    assert made == [{"cap": 0.3}]
    rec = res.record
    before = rec.t < 1.99
    after = rec.t > 2.01
    assert float(np.abs(rec.qdot_cmd[before]).max()) <= 0.3 + 1e-9
    assert float(np.abs(rec.qdot_cmd[after]).max()) <= 0.15 + 1e-9


def test_a_controllers_limits_cannot_change_behind_its_back() -> None:
    """``limits`` is a tuple (no append); assigning a new one is honoured at the next step."""
    kin = ArmKinematics(load_model(MODELS / "planar3r.xml"), "ee", "planar-xy")
    ctrl = FaultTolerantController(kin, ControllerConfig(), np.full(3, 2.0))
    assert isinstance(ctrl.limits, tuple)
    with pytest.raises(AttributeError):
        ctrl.limits.append(JointVelocityLimit(kin, 0.05))  # type: ignore[attr-defined]
    d = mujoco.MjData(kin.model)
    kin.set_q(d, np.array([0.0, 1.5, -1.0]))
    assert float(np.abs(_hold(kin, d, ctrl).qdot).max()) > 0.1  # relative-maximin self-moves fast
    ctrl.limits = (*ctrl.limits, JointVelocityLimit(kin, 0.05))
    assert float(np.abs(_hold(kin, d, ctrl).qdot).max()) <= 0.05 + 1e-12
    with pytest.raises(InputError):
        ctrl.limits = (object(),)  # type: ignore[assignment]


def test_optimised_start_honours_ft_secondary() -> None:
    """``initial.mode = "optimize"`` with ``ft-limits`` climbs ``ft_secondary``'s measure: the
    start is the one relative-maximin's own optimisation finds (before: left unoptimised)."""
    from ftcontrol.sim.simulation import build_simulation

    init = {"mode": "optimize", "optimize_from": "q", "q": [0.0, 1.5, -1.0], "optimize_search": "local"}
    ft = _scenario("planar3r_hold", initial=init, controller={"strategy": "ft-limits", "ft_secondary": "relative-maximin"})
    rm = _scenario("planar3r_hold", initial=init, controller={"strategy": "relative-maximin"})
    q_ft, q_rm = build_simulation(ft).q0, build_simulation(rm).q0
    np.testing.assert_array_equal(q_ft, q_rm)
    assert float(np.abs(q_ft - np.array([0.0, 1.5, -1.0])).max()) > 0.05
