"""ftcontrol: fault-tolerant redundancy resolution for kinematically redundant arms.

The local fault-tolerance measures of Roberts and Maciejewski (IEEE T-RA 12(4), 1996),
their analytic gradients, a QP resolved-rate controller that climbs them, MuJoCo
simulation with scripted locked-joint failures, and Rerun logging.

The measures and kinematics are importable from the top level::

    from ftcontrol import ArmKinematics, fault_tolerance, fault_tolerance_gradient, load_model

The controller (:mod:`ftcontrol.control.controller`), the simulation (:mod:`ftcontrol.sim.simulation`,
:func:`ftcontrol.experiments.runner.run_scenario`) and the logging (:mod:`ftcontrol.io.rerun_log`) live in
their own modules.
"""

from __future__ import annotations

from ftcontrol.core.gradients import FaultToleranceGradient, fault_tolerance_gradient
from ftcontrol.core.kinematics import ArmKinematics, Task, load_model
from ftcontrol.core.measures import (
    FaultTolerance,
    WorstSet,
    expected_reduced_manipulability,
    fault_tolerance,
    manipulability,
    null_vector,
    reduced_manipulability,
    relative_manipulability,
    set_reduced_manipulability,
    set_relative_manipulability,
    weighted_sum,
    weighted_worst_case,
    worst_case_set,
)

__version__ = "0.1.0"

__all__ = [
    "ArmKinematics",
    "FaultTolerance",
    "FaultToleranceGradient",
    "Task",
    "WorstSet",
    "__version__",
    "expected_reduced_manipulability",
    "fault_tolerance",
    "fault_tolerance_gradient",
    "load_model",
    "manipulability",
    "null_vector",
    "reduced_manipulability",
    "relative_manipulability",
    "set_reduced_manipulability",
    "set_relative_manipulability",
    "weighted_sum",
    "weighted_worst_case",
    "worst_case_set",
]
