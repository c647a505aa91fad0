"""Simulation of an arm under the fault-tolerant controller: scenario files
(:mod:`~ftcontrol.sim.scenario`, the ``[path]`` models in :mod:`~ftcontrol.sim.path_specs`),
target paths (:mod:`~ftcontrol.sim.trajectories`), the MuJoCo run
(:mod:`~ftcontrol.sim.simulation`) and its trace (:mod:`~ftcontrol.sim.trace`).

Imports flow one way: this package uses :mod:`ftcontrol.core` and :mod:`ftcontrol.control`,
never :mod:`ftcontrol.io`, :mod:`ftcontrol.experiments` or the CLI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ftcontrol._lazy import lazy_attributes

if TYPE_CHECKING:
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

_LAZY: dict[str, str] = {  # imported on first use (ftcontrol._lazy)
    "PATH_TYPES": "ftcontrol.sim.path_specs",
    "CircleSpec": "ftcontrol.sim.path_specs",
    "FigureEightSpec": "ftcontrol.sim.path_specs",
    "HoldSpec": "ftcontrol.sim.path_specs",
    "LineSpec": "ftcontrol.sim.path_specs",
    "PathSpec": "ftcontrol.sim.path_specs",
    "Waypoint": "ftcontrol.sim.path_specs",
    "WaypointsSpec": "ftcontrol.sim.path_specs",
    "make_path": "ftcontrol.sim.path_specs",
    "Scenario": "ftcontrol.sim.scenario",
    "load_scenario": "ftcontrol.sim.scenario",
    "scenario_from_dict": "ftcontrol.sim.scenario",
    "FailureSpec": "ftcontrol.sim.simulation",
    "Simulation": "ftcontrol.sim.simulation",
    "build_simulation": "ftcontrol.sim.simulation",
    "FailureEvent": "ftcontrol.sim.trace",
    "RunTrace": "ftcontrol.sim.trace",
    "CirclePath": "ftcontrol.sim.trajectories",
    "FigureEightPath": "ftcontrol.sim.trajectories",
    "HoldPath": "ftcontrol.sim.trajectories",
    "LinePath": "ftcontrol.sim.trajectories",
    "Path": "ftcontrol.sim.trajectories",
    "PathSample": "ftcontrol.sim.trajectories",
    "WaypointPath": "ftcontrol.sim.trajectories",
}

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)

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
