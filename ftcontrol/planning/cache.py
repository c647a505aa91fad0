"""A per-process cache of failure-tolerant plans (``ft-plan``).

A campaign runs many ``ft-plan`` cells of one task variant from the same start (one seed,
or the same seed's noise); they differ only in their failures, which come after the plan is
made, so they share one plan. :func:`~ftcontrol.planning.planner.plan_motion` is
deterministic in its inputs; the key holds all of them: the model file (path, size,
modification time), the scenario's ``[model]`` and ``[path]`` sections, the start
configuration's bytes, the start target, the speed limits and the search settings (the
seed strategies among them) and, when the settings search seed lanes and a seed runner is given, the whole scenario
but its name, description, start and failures (the seeds are its runs, :func:`ftcontrol.sim.simulation.seed_motions`). A hit
returns the same frozen :class:`~ftcontrol.planning.planner.FTPlan`: results are the same as
without the cache. (Each worker process of a campaign plans each variant it meets once; the
first cell, run before the workers fork, plans the first variant for all of them.)
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.memo import LRUCache, file_stamp
from ftcontrol.planning.oracle import build_reach_problem
from ftcontrol.planning.planner import PLAN_SEARCH, FTPlan, PlanSettings, Progress, SeedMotion, plan_motion
from ftcontrol.sim.clearance import Clearance
from ftcontrol.sim.obstacles import obstacle_limit
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.trajectories import Path as TargetPath

__all__ = ["CACHE_SIZE", "SeedRunner", "cached_plan", "plan_for"]

SeedRunner = Callable[[Scenario, NDArray[np.float64], Sequence[str]], dict[str, SeedMotion]]
"""Runs the seed strategies of a scenario without its failures from ``q0`` (rad) and returns
their motions (:func:`ftcontrol.sim.simulation.seed_motions`: the simulation layer provides it,
so that planning never imports the simulation that uses it)."""

CACHE_SIZE = 16
"""Plans kept per process (least recently used dropped first)."""

_NOT_IN_SEEDS = {"name", "description", "seed", "initial", "failures"}
"""Scenario fields the seed runs do not depend on (their start is ``q0``, in the key)."""

_CACHE: LRUCache[tuple[Any, ...], FTPlan] = LRUCache(CACHE_SIZE)


def plan_for(kin: ArmKinematics, path: TargetPath, q0: NDArray[np.float64], speed: NDArray[np.float64],
             settings: PlanSettings = PLAN_SEARCH, *, progress: Progress | None = None,
             clearance: Clearance | None = None, scenario: Scenario | None = None,
             seed_runner: SeedRunner | None = None) -> FTPlan:
    """The plan of ``path`` from ``q0`` under the joint speed limits ``speed`` (rad/s), no cache
    (``progress``: see :func:`~ftcontrol.planning.planner.plan_motion`; ``clearance``: the
    obstacles' query, every planned and continued configuration keeps its margin).

    With ``scenario`` (the one ``path`` comes from) and ``seed_runner``
    (:func:`ftcontrol.sim.simulation.seed_motions`) the seed strategies ``settings.seeds`` are
    run from ``q0`` and searched as seed lanes; the plan's ``planning_time`` includes those
    runs. Without them, no seed lanes."""
    t0 = time.perf_counter()
    seeds: dict[str, SeedMotion] | None = None
    if scenario is not None and seed_runner is not None and settings.seeds:
        seeds = seed_runner(scenario, q0, settings.seeds)
    seeding = time.perf_counter() - t0
    margin = 0.0 if clearance is None else clearance.margin
    problem = build_reach_problem(kin, path, samples=settings.samples, speed=speed, clearance=clearance,
                                  clearance_margin=margin)
    plan = plan_motion(problem, q0, settings, progress=progress, seeds=seeds)
    return dataclasses.replace(plan, planning_time=plan.planning_time + seeding) if seeds else plan


def cached_plan(sc: Scenario, kin: ArmKinematics, path: TargetPath, q0: NDArray[np.float64],
                speed: NDArray[np.float64], settings: PlanSettings = PLAN_SEARCH, *,
                seed_runner: SeedRunner | None = None) -> FTPlan:
    """:func:`plan_for`, computed once per key (module docstring) in this process (with seed
    lanes when ``seed_runner`` is given)."""
    start = path.sample(0.0).position
    key = (*file_stamp(sc.model_path), sc.model.model_dump_json(), sc.path.model_dump_json(),
           np.asarray(q0, dtype=np.float64).tobytes(), np.asarray(start, dtype=np.float64).tobytes(),
           np.asarray(speed, dtype=np.float64).tobytes(), repr(settings), tuple(ob.model_dump_json() for ob in sc.obstacles),
           json.dumps(obstacle_limit(sc), sort_keys=True),
           sc.model_dump_json(exclude=_NOT_IN_SEEDS) if settings.seeds and seed_runner is not None else "")
    return _CACHE.get_or_make(key, lambda: plan_for(
        kin, path, q0, speed, settings, clearance=Clearance.for_scenario(sc) if sc.obstacles else None, scenario=sc,
        seed_runner=seed_runner))
