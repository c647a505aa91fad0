"""Simulation of an arm under the fault-tolerant controller: scenario files
(:mod:`~ftcontrol.sim.scenario`, the ``[path]`` models in :mod:`~ftcontrol.sim.path_specs`),
target paths (:mod:`~ftcontrol.sim.trajectories`), the MuJoCo run
(:mod:`~ftcontrol.sim.simulation`) and its trace (:mod:`~ftcontrol.sim.trace`).

Imports flow one way: this package uses :mod:`ftcontrol.core` and :mod:`ftcontrol.control`,
never :mod:`ftcontrol.io`, :mod:`ftcontrol.experiments` or the CLI.
"""

from ftcontrol.sim.path_specs import (
    PATH_TYPES,
    CircleSpec,
    FigureEightSpec,
    HoldSpec,
    LineSpec,
    PathSpec,
    Waypoint,
    WaypointsSpec,
    make_path,
)
from ftcontrol.sim.scenario import Scenario, load_scenario, scenario_from_dict
from ftcontrol.sim.simulation import FailureSpec, Simulation, build_simulation
from ftcontrol.sim.trace import FailureEvent, RunTrace
from ftcontrol.sim.trajectories import (
    CirclePath,
    FigureEightPath,
    HoldPath,
    LinePath,
    Path,
    PathSample,
    WaypointPath,
)

__all__ = [
    "PATH_TYPES",
    "CirclePath",
    "CircleSpec",
    "FailureEvent",
    "FailureSpec",
    "FigureEightPath",
    "FigureEightSpec",
    "HoldPath",
    "HoldSpec",
    "LinePath",
    "LineSpec",
    "Path",
    "PathSample",
    "PathSpec",
    "RunTrace",
    "Scenario",
    "Simulation",
    "Waypoint",
    "WaypointPath",
    "WaypointsSpec",
    "build_simulation",
    "load_scenario",
    "make_path",
    "scenario_from_dict",
]
