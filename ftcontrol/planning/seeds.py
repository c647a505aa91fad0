"""The planner's seed lanes: the nominal motions of local strategies (issue 25).

A seed is a strategy's run of the scenario without its ``[[failures]]`` (MuJoCo physics, the
motion the risk map judges for that strategy, :func:`ftcontrol.experiments.risk.nominal_motion`),
started from the plan's start ``q_0`` (``[initial] mode = "q"``: the plan starts where the
ft-plan arm is; for a keyframe or fixed start this is the strategy's own start). The planner
(:func:`~ftcontrol.planning.planner.plan_motion`) samples it at its layer instants and
projects it onto the path, so its plan survives at least as many locks as each seed.

A run of the default iiwa scenario (8 s at 100 Hz) takes about a second; between the
planner's samples (8 s / 48) the seeds move at most 0.3 (min-norm) and 0.46
(relative-maximin) of the link bound, so they pass the link test with a wide margin.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ftcontrol.planning.planner import SeedMotion
from ftcontrol.sim.scenario import Scenario

__all__ = ["seed_motions"]


def seed_motions(sc: Scenario, q0: NDArray[np.float64], strategies: Sequence[str]) -> dict[str, SeedMotion]:
    """Each of ``strategies``' runs of ``sc`` without failures from ``q0`` (rad), as
    :class:`~ftcontrol.planning.planner.SeedMotion` records (the control steps' times and
    measured joint angles).

    Raises:
        ScenarioError, InputError: a strategy that does not apply to the arm (its own one-line error).
    """
    from ftcontrol.sim.simulation import build_simulation  # the simulation imports the plan cache

    free = sc.with_overrides(failures=[], initial={"mode": "q", "q": [float(x) for x in np.asarray(q0)]})
    out: dict[str, SeedMotion] = {}
    for name in strategies:
        rec = build_simulation(free, strategy=name).run()
        n = rec.size
        out[name] = SeedMotion(np.asarray(rec.t[:n], dtype=np.float64).copy(), np.asarray(rec.q[:n], dtype=np.float64).copy())
    return out
