"""The failure-tolerant planner (ftcontrol.planning.planner) against closed-form truth on the
equal-link planar 3R (tests/planning/planar_closed_form.py): where a motion exists from the
start whose every configuration survives every single lock (dynamic programming over the
closed-form self-motion manifold), the plan survives every single lock on a time grid five
times finer than the planner's, judged by the closed-form branches, not by the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS
from planar_closed_form import closed_form, lock_viable, tolerant_motion_exists

from ftcontrol.errors import InputError
from ftcontrol.planning.oracle import build_reach_problem
from ftcontrol.planning.planner import PlanSettings, plan_motion
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

SETTINGS = PlanSettings(samples=12, candidates=8, lock_every=1, attractor_every=3, attractor_draws=12)


def _setup(offset: list[float], q0: list[float]) -> tuple:
    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml").with_overrides(
        initial={"mode": "q", "q": q0}, path={"type": "line", "duration": 3.0, "offset": offset})
    sim = build_simulation(sc, strategy="min-norm")
    problem = build_reach_problem(sim.kinematics, sim.path, samples=SETTINGS.samples, speed=sim.controller.velocity_limits)
    return sim, problem


def fine_violations(sim, plan, factor: int = 5) -> list[tuple[int, float]]:  # type: ignore[no-untyped-def]
    """``(joint, time)`` of every lock of the plan, on a grid ``factor`` times finer, whose
    closed-form branch does not reach the rest of the path (the plan interpolated linearly;
    the configuration projected onto the path along the locked arm's branch nearest to it)."""
    times = np.linspace(0.0, sim.path.duration, SETTINGS.samples * factor + 1)
    points = np.array([sim.path.sample(float(t)).position[:2] for t in times])
    bad = []
    for k, t in enumerate(times):
        q, _ = plan.at(float(t))
        for i in range(3):
            sols = closed_form(i, float(q[i]), points[k])
            if not sols:
                bad.append((i, float(t)))
                continue
            nearest = min(sols.values(), key=lambda b: float(np.max(np.abs(b - q))))
            assert float(np.max(np.abs(nearest - q))) < 0.15  # the interpolated plan is near the path's branch
            if not lock_viable(nearest, i, points, k, max_jump=0.35):
                bad.append((i, float(t)))
    return bad


def test_plan_survives_every_lock_where_a_tolerant_motion_exists() -> None:
    """From (0.2, 1.0, -0.6) along a 1 m line: the closed form says a motion exists; the
    min-norm nominal loses some locks, the plan none, on the fine grid either."""
    sim, pr = _setup([-1.0, 0.2, 0.0], [0.2, 1.0, -0.6])
    points = pr.positions[:, :2]
    assert tolerant_motion_exists(sim.q0, points, pr.link_bound(0), pr.max_jump)
    plan = plan_motion(pr, sim.q0, SETTINGS)
    assert plan.nominal_score < plan.locks  # the nominal alone is not tolerant: the test is not vacuous
    assert plan.score == plan.locks
    assert fine_violations(sim, plan) == []
    # the plan is a motion on the path within the speed limits, from the start
    assert np.allclose(plan.q[0], sim.q0, atol=1e-6)
    for k in range(SETTINGS.samples):
        assert np.all(np.abs(plan.q[k + 1] - plan.q[k]) <= pr.link_bound(k) + 1e-9)
        p, _ = sim.kinematics.forward(plan.q[k + 1])
        assert np.linalg.norm(p[:2] - points[k + 1]) < 1e-5


def test_plan_is_at_least_the_nominal_where_no_tolerant_motion_exists() -> None:
    """From the campaign's start (0, 1.5, -1) a lock of j1 at the start is already fatal
    (the closed form: no tolerant motion); the plan still survives at least what the
    nominal does, and its verdicts at the samples agree with the closed form."""
    sim, pr = _setup([-1.2, 0.6, 0.0], [0.0, 1.5, -1.0])
    points = pr.positions[:, :2]
    assert not tolerant_motion_exists(sim.q0, points, pr.link_bound(0), pr.max_jump)
    plan = plan_motion(pr, sim.q0, SETTINGS)
    assert plan.nominal_score <= plan.score < plan.locks
    for b, k in enumerate(plan.lock_instants):
        for i in range(3):
            assert bool(plan.survives[i, b]) == lock_viable(plan.q[k], i, points, int(k), pr.max_jump)


def test_planner_rejects_mismatched_settings() -> None:
    sim, pr = _setup([-1.0, 0.2, 0.0], [0.2, 1.0, -0.6])
    with pytest.raises(InputError, match="samples"):
        plan_motion(pr, sim.q0, PlanSettings(samples=24))
    with pytest.raises(InputError, match="candidates"):
        PlanSettings(candidates=0)
