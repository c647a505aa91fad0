"""The strategy registry and the controller configuration: one source of truth each."""

from __future__ import annotations


import numpy as np
import pytest

from ftcontrol.control import (
    STRATEGIES,
    ConfigError,
    ControllerConfig,
    FaultTolerantController,
    Strategy,
    StrategyContext,
    StrategyTerms,
    applicable_strategies,
    check_strategy,
    get_strategy,
    register_strategy,
    strategy_names,
)
from ftcontrol.control.strategies import ascent_terms
from ftcontrol.core import ArmKinematics, load_model
from ftcontrol.errors import InputError
from conftest import MODELS



def test_registry_knows_every_strategy_class_and_name() -> None:
    assert len(STRATEGIES) == 11 and len(set(STRATEGIES)) == 11
    for name in STRATEGIES:
        info = get_strategy(name)
        assert info.summary
        objective = info.setup(ControllerConfig(strategy=name)).objective
        assert isinstance(objective, Strategy)
        if info.cls is not None:  # a one-objective strategy: its class, by its name
            assert info.name == name == info.cls.name and isinstance(objective, info.cls)
    assert get_strategy("ft-limits").cls is None  # a factory: an objective plus a limit


@pytest.mark.parametrize("redundancy", [0, 1, 2, 3])
def test_applicability_follows_min_redundancy(redundancy: int) -> None:
    ok = applicable_strategies(redundancy)
    assert ("pairwise-maximin" in ok) == (redundancy >= 2)
    for name in STRATEGIES:
        why = check_strategy(name, redundancy)
        assert (why is None) == (name in ok)
        if why is not None:
            assert name in why and str(redundancy) in why


def test_unknown_strategy_lists_the_valid_names() -> None:
    with pytest.raises(InputError) as info:
        get_strategy("nope", field="--strategy")
    assert info.value.field == "--strategy"
    for name in STRATEGIES:
        assert name in str(info.value)


def test_scenario_and_library_share_one_configuration() -> None:
    from ftcontrol.sim.scenario import Scenario

    assert Scenario.model_fields["controller"].annotation is ControllerConfig
    cfg = ControllerConfig()
    assert cfg.dt == pytest.approx(1.0 / cfg.rate)
    assert cfg.with_changes(strategy="min-norm").strategy == "min-norm"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"secondary_speed": 0.0}, "secondary_speed"),
        ({"rate": float("inf")}, "rate"),
        ({"damping": -1.0}, "damping"),
        ({"velocity_limits": (1.0, 0.0)}, "velocity_limits"),
        ({"speed_boost": 2.0}, "speed_boost"),
        ({"strategy": "fastest"}, "strategy"),
    ],
)
def test_bad_configuration_names_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError) as info:
        ControllerConfig(**kwargs)  # type: ignore[arg-type]
    assert info.value.field == field
    assert "\n" not in str(info.value)


class _TowardsZero(Strategy):
    """Gradient ascent on ``-||q||^2 / 2`` (a user strategy for the test)."""

    name = "test-towards-zero"

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        return ascent_terms(ctx, -self.q)


def test_a_registered_user_strategy_runs_in_the_controller() -> None:
    """A user strategy joins the registry and is then usable by name; its null-space motion
    lowers its own objective while the task velocity stays exactly as commanded."""
    register_strategy(_TowardsZero)
    assert "test-towards-zero" in strategy_names()
    kin = ArmKinematics(load_model(MODELS / "planar3r.xml"), "ee", "planar-xy")
    ctrl = FaultTolerantController(kin, ControllerConfig(strategy="test-towards-zero", floor_avoidance=False), np.full(3, 2.0))
    import mujoco

    d = mujoco.MjData(kin.model)
    q = np.array([0.3, 1.2, -0.9])
    kin.set_q(d, q)
    _TowardsZero.q = q  # type: ignore[attr-defined]
    pos, R = kin.site_pose(d)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    out = ctrl.step(d, pos, quat, np.zeros(3), np.zeros(3))
    J = kin.evaluate(q, hessian=False).J
    assert np.allclose(J @ out.qdot, 0.0, atol=1e-9)  # holding the point: no task motion
    assert float(q @ out.qdot) < 0  # ||q|| decreases along the self-motion
