"""The mathematics: the paper's fault-tolerance measures (:mod:`~ftcontrol.core.measures`),
their analytic gradients (:mod:`~ftcontrol.core.gradients`), and the task Jacobian and
kinematic Hessian of a MuJoCo arm (:mod:`~ftcontrol.core.kinematics`, :mod:`~ftcontrol.core.task`).
Nothing here simulates, controls or writes files."""

from ftcontrol.core.gradients import FaultToleranceGradient, GradientLike, LazyGradient, fault_tolerance_gradient
from ftcontrol.core.kinematics import ArmKinematics, KinematicState, load_model
from ftcontrol.core.measures import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    FaultTolerance,
    WorstSet,
    all_set_relative_manipulability,
    expected_reduced_manipulability,
    fault_tolerance,
    fault_tolerant_joints,
    intolerant_joints,
    manipulability,
    null_vector,
    rank,
    reduced_manipulability,
    relative_manipulability,
    set_reduced_manipulability,
    set_relative_manipulability,
    theorem1_intolerant,
    weighted_sum,
    weighted_worst_case,
    worst_case_set,
)
from ftcontrol.core.task import TASK_ROW_NAMES, Task

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "TASK_ROW_NAMES",
    "ArmKinematics",
    "FaultTolerance",
    "FaultToleranceGradient",
    "GradientLike",
    "KinematicState",
    "LazyGradient",
    "Task",
    "WorstSet",
    "all_set_relative_manipulability",
    "expected_reduced_manipulability",
    "fault_tolerance",
    "fault_tolerance_gradient",
    "fault_tolerant_joints",
    "intolerant_joints",
    "load_model",
    "manipulability",
    "null_vector",
    "rank",
    "reduced_manipulability",
    "relative_manipulability",
    "set_reduced_manipulability",
    "set_relative_manipulability",
    "theorem1_intolerant",
    "weighted_sum",
    "weighted_worst_case",
    "worst_case_set",
]
