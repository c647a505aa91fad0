"""Failure-tolerant planning over the whole path (issue 25): the reachability oracle
(:mod:`ftcontrol.planning.oracle`) and the planner of the nominal motion
(:mod:`ftcontrol.planning.planner`)."""

from ftcontrol.planning.oracle import (
    DEFAULT_SAMPLES,
    LockVerdict,
    ReachProblem,
    ReducedArmIK,
    SurvivalMap,
    build_reach_problem,
    lock_survives,
    survival_map,
)

__all__ = [
    "DEFAULT_SAMPLES",
    "LockVerdict",
    "ReachProblem",
    "ReducedArmIK",
    "SurvivalMap",
    "build_reach_problem",
    "lock_survives",
    "survival_map",
]
