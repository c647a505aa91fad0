"""ftcontrol: fault-tolerant redundancy resolution for kinematically redundant arms.

The local fault-tolerance measures of Roberts and Maciejewski (IEEE T-RA 12(4), 1996),
their analytic gradients, a QP resolved-rate controller that climbs them, MuJoCo
simulation with scripted locked-joint failures, and Rerun logging.

The package is layered, each layer importing only the ones before it:

======================  ==================================================================
``ftcontrol.core``      measures, gradients, task Jacobian and kinematic Hessian
``ftcontrol.control``   controller configuration, strategies (and their registry), limits,
                        QP build/solve, the controller
``ftcontrol.sim``       scenario schema, target paths, physics and failures, simulation, trace
``ftcontrol.io``        summaries, Rerun recordings, atomic writes, the DH model builder
``ftcontrol.experiments``  one run, strategy comparisons, failure-injection campaigns, figures
``ftcontrol.cli``       the ``ftcontrol`` command (the only module that knows argparse)
======================  ==================================================================

The names most users need are importable from the top level::

    from ftcontrol import ArmKinematics, fault_tolerance, load_model
    kin = ArmKinematics(load_model("models/planar3r.xml"), "ee", "planar-xy")
    ft = fault_tolerance(kin.evaluate([0.0, 1.0, -1.0]).J)   # ft.r: (n,) r_i, ft.w: w

    from ftcontrol import load_scenario, run_scenario
    result = run_scenario(load_scenario("scenarios/planar3r_hold.toml"), out_dir=Path("runs/p3"))
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ftcontrol.control import (
    STRATEGIES,
    ControllerConfig,
    FaultTolerantController,
    Strategy,
    StrategyContext,
    StrategyInfo,
    StrategyTerms,
    applicable_strategies,
    check_strategy,
    get_strategy,
    make_strategy,
    register_strategy,
    strategy_names,
)
from ftcontrol.core import (
    ArmKinematics,
    FaultTolerance,
    FaultToleranceGradient,
    Task,
    WorstSet,
    expected_reduced_manipulability,
    fault_tolerance,
    fault_tolerance_gradient,
    load_model,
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
from ftcontrol.errors import FtcontrolError, InputError

if TYPE_CHECKING:
    from ftcontrol.experiments.runner import RunResult, run_scenario
    from ftcontrol.sim.scenario import Scenario, load_scenario

__version__ = "0.1.0"

_LAZY = {
    # imported on first use: the simulation and the writers pull in MuJoCo rendering and Rerun
    "Scenario": "ftcontrol.sim.scenario",
    "load_scenario": "ftcontrol.sim.scenario",
    "RunResult": "ftcontrol.experiments.runner",
    "run_scenario": "ftcontrol.experiments.runner",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ftcontrol' has no attribute {name!r}")


__all__ = [
    "STRATEGIES",
    "ArmKinematics",
    "ControllerConfig",
    "FaultTolerance",
    "FaultToleranceGradient",
    "FaultTolerantController",
    "FtcontrolError",
    "InputError",
    "RunResult",
    "Scenario",
    "Strategy",
    "StrategyContext",
    "StrategyInfo",
    "StrategyTerms",
    "Task",
    "WorstSet",
    "__version__",
    "applicable_strategies",
    "check_strategy",
    "expected_reduced_manipulability",
    "fault_tolerance",
    "fault_tolerance_gradient",
    "get_strategy",
    "load_model",
    "load_scenario",
    "make_strategy",
    "manipulability",
    "null_vector",
    "reduced_manipulability",
    "register_strategy",
    "relative_manipulability",
    "run_scenario",
    "set_reduced_manipulability",
    "set_relative_manipulability",
    "strategy_names",
    "weighted_sum",
    "weighted_worst_case",
    "worst_case_set",
]
