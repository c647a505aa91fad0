"""The planner's seed lanes (ftcontrol.planning.planner, ftcontrol.sim.simulation.seed_motions): the plan
never scores below a local strategy's nominal motion it could have chosen. Each seed's score
is recomputed here independently of the dynamic programme (the oracle's survival map of the
seed's searched motion), and the seed motion is checked against the physics run it came from."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SCENARIOS, write_planar3r_scenario
from test_planner import SETTINGS, _setup

from ftcontrol.errors import InputError
from ftcontrol.planning.cache import cached_plan
from ftcontrol.planning.oracle import build_reach_problem, survival_map
from ftcontrol.planning.planner import DEFAULT_SEEDS, PlanSettings, plan_motion
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation, seed_motions


def _check_at_least_seeds(sim, pr, plan, seeds) -> None:  # type: ignore[no-untyped-def]
    for name, motion in seeds.items():
        lane = plan.seed_q[name]
        assert plan.seed_linked[name]
        # the lane is the physics run at the layer instants, corrected onto the path (its tracking
        # error only: up to 15 mrad on the iiwa's circle run four times faster)
        assert float(np.abs(lane - motion.at(pr.times)).max()) < 0.02
        for k in range(1, pr.samples):
            p, _ = sim.kinematics.forward(lane[k])
            assert np.linalg.norm(p[: pr.positions.shape[1]] - pr.positions[k]) < 1e-5
        independent = survival_map(pr, lane, instants=plan.lock_instants.tolist()).survives
        assert np.array_equal(independent, plan.seed_survives[name])
        assert plan.score >= int(independent.sum())
    assert plan.score >= plan.nominal_score
    for k in range(pr.samples - 1):  # the plan is still a motion within the speed limits
        assert np.all(np.abs(plan.q[k + 1] - plan.q[k]) <= pr.link_bound(k) + 1e-9)


@pytest.mark.parametrize("offset,q0", [([-1.0, 0.2, 0.0], [0.2, 1.0, -0.6]), ([-1.2, 0.6, 0.0], [0.0, 1.5, -1.0])])
def test_plan_scores_at_least_each_seed_on_the_planar_3r(offset, q0) -> None:  # type: ignore[no-untyped-def]
    sim, pr = _setup(offset, q0)
    seeds = seed_motions(sim.scenario, sim.q0, DEFAULT_SEEDS)
    plan = plan_motion(pr, sim.q0, SETTINGS, seeds=seeds)
    assert set(plan.seed_scores) == set(DEFAULT_SEEDS)
    _check_at_least_seeds(sim, pr, plan, seeds)


def test_a_starved_search_falls_back_on_the_best_seed() -> None:
    """With one node per layer and no attractors the search alone is the min-norm nominal;
    relative-maximin's motion survives more locks (not vacuous), and the plan takes it."""
    sim, pr = _setup([-1.2, 0.6, 0.0], [0.0, 1.5, -1.0])
    starved = PlanSettings(samples=SETTINGS.samples, candidates=1, lock_every=1, attractor_draws=0, attractors=0)
    seeds = seed_motions(sim.scenario, sim.q0, DEFAULT_SEEDS)
    alone = plan_motion(pr, sim.q0, starved)
    assert alone.score == alone.nominal_score  # nothing but the nominal in the graph
    plan = plan_motion(pr, sim.q0, starved, seeds=seeds)
    assert plan.seed_scores["relative-maximin"] > alone.score
    assert plan.score >= max(plan.seed_scores.values())
    _check_at_least_seeds(sim, pr, plan, seeds)


def test_plan_scores_at_least_each_seed_on_the_iiwa() -> None:
    """The default scenario's pose task (6-D, one degree of redundancy), 2 s of its circle."""
    sc = load_scenario(SCENARIOS / "iiwa_pose_circle.toml").with_overrides(
        failures=[], path={"type": "circle", "duration": 2.0, "radius": 0.10, "normal": [0, 0, 1], "tolerance": 0.005})
    sim = build_simulation(sc, strategy="relative-maximin")
    settings = PlanSettings(samples=8, candidates=4, lock_every=2, attractor_every=4, attractor_draws=4, attractors=1)
    pr = build_reach_problem(sim.kinematics, sim.path, samples=settings.samples, speed=sim.controller.velocity_limits)
    seeds = seed_motions(sc, sim.q0, DEFAULT_SEEDS)
    plan = plan_motion(pr, sim.q0, settings, seeds=seeds)
    _check_at_least_seeds(sim, pr, plan, seeds)


def test_seeds_are_part_of_the_cache_key_and_of_plan_json(tmp_path) -> None:  # type: ignore[no-untyped-def]
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=1.0))
    sim = build_simulation(sc, strategy="relative-maximin")
    small = PlanSettings(samples=6, candidates=3, attractor_draws=2)
    args = (sc, sim.kinematics, sim.path, sim.q0, sim.controller.velocity_limits)
    with_seeds = cached_plan(*args, small, seed_runner=seed_motions)
    without = cached_plan(*args, dataclasses.replace(small, seeds=()), seed_runner=seed_motions)
    assert with_seeds is not without and without.seed_q == {} and set(with_seeds.seed_q) == set(DEFAULT_SEEDS)
    assert cached_plan(*args, small, seed_runner=seed_motions) is with_seeds
    only_mn = cached_plan(*args, dataclasses.replace(small, seeds=("min-norm",)), seed_runner=seed_motions)
    assert set(only_mn.seed_q) == {"min-norm"}
    # a controller setting changes the seed runs: a new plan
    other = sc.with_overrides(controller={"gain": sc.controller.gain * 2})
    assert cached_plan(other, *args[1:], small, seed_runner=seed_motions) is not with_seeds
    doc = with_seeds.to_dict()["seeds"]
    assert doc["min-norm"]["score"] == with_seeds.seed_scores["min-norm"] and doc["min-norm"]["linked"] is True
    with pytest.raises(InputError, match="seeds"):
        PlanSettings(seeds=["min-norm"])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ft-plan"):
        PlanSettings(seeds=("ft-plan",))
