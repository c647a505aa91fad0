"""The controller: its configuration, the strategies and their registry, the limits, the QP
(built by pure ``build_*`` functions, solved by ``solve_*``) and the resolved-rate
:class:`FaultTolerantController` that puts them together."""

from ftcontrol.control.config import SOLVERS, ConfigError, ControllerConfig
from ftcontrol.control.controller import ControlOutput, FaultTolerantController, orientation_error
from ftcontrol.control.limits import FloorLimit, JointBoxLimit, Limit, LimitConstraint, WorkingJoints, combine_constraints
from ftcontrol.control.problem import ControlProblem, build_control_problem, build_slack_problem
from ftcontrol.control.solvers import WarmOSQP, solve_control_problem
from ftcontrol.control.strategies import (
    STRATEGIES,
    Strategy,
    StrategyContext,
    StrategyInfo,
    StrategyTerms,
    applicable_strategies,
    check_strategy,
    get_strategy,
    make_strategy,
    pair_gradients,
    pair_relative_gradients,
    register_strategy,
    strategy_names,
)

__all__ = [
    "SOLVERS",
    "STRATEGIES",
    "ConfigError",
    "ControlOutput",
    "ControlProblem",
    "ControllerConfig",
    "FaultTolerantController",
    "FloorLimit",
    "JointBoxLimit",
    "Limit",
    "LimitConstraint",
    "Strategy",
    "StrategyContext",
    "StrategyInfo",
    "StrategyTerms",
    "WarmOSQP",
    "WorkingJoints",
    "applicable_strategies",
    "build_control_problem",
    "build_slack_problem",
    "check_strategy",
    "combine_constraints",
    "get_strategy",
    "make_strategy",
    "orientation_error",
    "pair_gradients",
    "pair_relative_gradients",
    "register_strategy",
    "solve_control_problem",
    "strategy_names",
]
