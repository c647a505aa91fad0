"""The strategy registry: the one place that knows every strategy's name, what it sets up
and the arms it applies to.

A strategy is set up as an objective and the limits it brings (:class:`StrategySetup`): a
plain strategy is its objective alone; ``ft-limits`` is the objective ``ft_secondary`` plus
the certified artificial joint limits (:func:`~ftcontrol.control.strategies.ftlimits.ft_limits`).
The CLI takes its ``choices`` from :data:`STRATEGIES`, the scenario schema and
:class:`~ftcontrol.control.config.ControllerConfig` validate names with :func:`get_strategy`,
and :func:`check_strategy` says whether a strategy applies to an arm of a given degree of
redundancy ``n - m`` without building anything. A user strategy joins the registry with
:func:`register_strategy` (a :class:`Strategy` subclass) or :func:`register_strategy_setup`
(a factory) and is then usable everywhere by its name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ftcontrol.control.strategies.ascent import Manipulability, MinNorm, RelativeGradient, RelativeSoftmin, WeightedSum
from ftcontrol.control.strategies.base import NoTerm, Strategy, StrategySetup
from ftcontrol.control.strategies.ftlimits import ft_limits
from ftcontrol.control.strategies.ftplan import DEFAULT_SECONDARY, PlannedNominal
from ftcontrol.control.strategies.maximin import PairwiseMaximin, ReducedMaximin, RelativeMaximin, WeightedMin
from ftcontrol.errors import InputError

__all__ = [
    "STRATEGIES",
    "StrategyInfo",
    "StrategySetup",
    "applicable_strategies",
    "check_strategy",
    "get_strategy",
    "has_secondary_motion",
    "make_strategy",
    "register_strategy",
    "register_strategy_setup",
    "strategy_names",
    "strategy_setup",
]


SetupFactory = Callable[[Any], StrategySetup]
"""``setup(config)``: the :class:`StrategySetup` under a controller configuration (or None)."""


@dataclass(frozen=True)
class StrategyInfo:
    """A registered strategy.

    Attributes:
        name: the name used in scenarios and on the command line.
        setup: its factory (see :data:`SetupFactory`).
        min_redundancy: the degree of redundancy ``n - m`` the arm needs.
        summary: one line saying what it climbs (the class docstring's first line).
        cls: the :class:`Strategy` subclass, for a strategy that is one objective; None for a factory.
    """

    name: str
    setup: SetupFactory
    min_redundancy: int
    summary: str
    cls: type[Strategy] | None = None

    def applies(self, redundancy: int) -> bool:
        """Whether an arm with ``redundancy = n - m`` degrees of redundancy can use it."""
        return redundancy >= self.min_redundancy


_REGISTRY: dict[str, StrategyInfo] = {}


def register_strategy(cls: type[Strategy]) -> type[Strategy]:
    """Add a :class:`Strategy` subclass to the registry under ``cls.name`` (usable as a
    class decorator). Registering a name twice replaces the earlier class.

    Raises:
        TypeError: ``cls`` is not a Strategy subclass.
        ValueError: the name is empty or ``min_redundancy`` is negative.
    """
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise TypeError(f"register_strategy needs a Strategy subclass, got {cls!r}")
    if not cls.name or cls.min_redundancy < 0:
        raise ValueError(f"strategy {cls.__name__}: needs a name and min_redundancy >= 0")
    doc = (cls.__doc__ or "").strip().splitlines()
    _REGISTRY[cls.name] = StrategyInfo(cls.name, lambda config: StrategySetup(cls()), int(cls.min_redundancy),
                                       doc[0] if doc else "", cls)
    return cls


def register_strategy_setup(name: str, setup: SetupFactory, *, summary: str = "", min_redundancy: int = 0) -> SetupFactory:
    """Add a strategy made by a factory ``setup(config) -> StrategySetup`` (an objective and
    the limits it brings) under ``name``."""
    if not name or min_redundancy < 0 or not callable(setup):
        raise ValueError(f"strategy {name!r}: needs a name, a callable setup and min_redundancy >= 0")
    _REGISTRY[name] = StrategyInfo(name, setup, int(min_redundancy), summary)
    return setup


for _cls in (
    MinNorm,
    Manipulability,
    RelativeGradient,
    RelativeSoftmin,
    RelativeMaximin,
    ReducedMaximin,
    WeightedMin,
    WeightedSum,
    PairwiseMaximin,
):
    register_strategy(_cls)
register_strategy_setup(
    "ft-limits", lambda config: ft_limits(make_strategy("min-norm" if config is None else config.ft_secondary or "min-norm")),
    summary="Certified artificial joint limits until the first failure, inside them a secondary objective (min-norm by default).",
)



def _ft_plan(config: Any) -> StrategySetup:
    """``ft-plan``: the planned nominal, recovering with ``ft_secondary`` when the scenario sets
    it, else :data:`~ftcontrol.control.strategies.ftplan.DEFAULT_SECONDARY`."""
    name = (None if config is None else config.ft_secondary) or DEFAULT_SECONDARY
    return StrategySetup(PlannedNominal(make_strategy(name, config)))


register_strategy_setup(
    "ft-plan", _ft_plan,
    summary="Track a nominal motion planned over the whole path to survive the most single locks, then recover "
            "with a secondary (relative-maximin by default).",
)

STRATEGIES: tuple[str, ...] = tuple(_REGISTRY)
"""Names of the built-in strategies, in a stable order (see :func:`strategy_names` for the
registry as it is now, user strategies included)."""


def strategy_names() -> tuple[str, ...]:
    """Every registered strategy's name, built-in ones first."""
    return tuple(_REGISTRY)


def get_strategy(name: str, *, field: str = "strategy") -> StrategyInfo:
    """The registered strategy ``name``.

    Raises:
        InputError: unknown name (the message lists the valid names; ``field`` names the
            option or scenario field it came from).
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown strategy {name!r}; valid: {', '.join(_REGISTRY)}", field=field) from None


def strategy_setup(config: Any) -> StrategySetup:
    """The objective and limit factories of ``config.strategy`` under ``config`` (a
    :class:`~ftcontrol.control.config.ControllerConfig`)."""
    return get_strategy(config.strategy).setup(config)


def make_strategy(name: str, config: Any = None) -> Strategy:
    """The objective of the strategy ``name`` (under ``config`` when given; see
    :func:`get_strategy` for errors)."""
    return get_strategy(name).setup(config).objective


def has_secondary_motion(objective: Strategy) -> bool:
    """Whether ``objective`` can move the arm in the task's null space (anything but a
    declared :class:`~ftcontrol.control.strategies.base.NoTerm`)."""
    return not isinstance(objective.term(), NoTerm)


def check_strategy(name: str, redundancy: int) -> str | None:
    """Why strategy ``name`` does not apply to an arm with ``redundancy`` degrees of
    redundancy, or None when it does."""
    info = get_strategy(name)
    if info.applies(redundancy):
        return None
    return f"{name} needs {info.min_redundancy} or more degrees of redundancy; this arm has {redundancy}"


def applicable_strategies(redundancy: int) -> tuple[str, ...]:
    """The registered strategies that apply to an arm with ``redundancy = n - m``."""
    return tuple(n for n, info in _REGISTRY.items() if info.applies(redundancy))
