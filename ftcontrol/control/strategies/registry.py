"""The strategy registry: the one place that knows every strategy's name, its class and the
arms it applies to.

The CLI takes its ``choices`` from :data:`STRATEGIES`, the scenario schema and
:class:`~ftcontrol.control.config.ControllerConfig` validate names with
:func:`get_strategy`, and :func:`check_strategy` says whether a strategy applies to an arm
of a given degree of redundancy ``n - m`` without building anything. A user strategy joins
the registry with :func:`register_strategy` and is then usable everywhere by its name.
"""

from __future__ import annotations

from dataclasses import dataclass

from ftcontrol.control.strategies.ascent import Manipulability, MinNorm, RelativeGradient, RelativeSoftmin, WeightedSum
from ftcontrol.control.strategies.base import Strategy
from ftcontrol.control.strategies.ftlimits import FTLimits
from ftcontrol.control.strategies.maximin import ReducedMaximin, RelativeMaximin, WeightedMin
from ftcontrol.control.strategies.pairwise import PairwiseMaximin
from ftcontrol.errors import InputError

__all__ = [
    "STRATEGIES",
    "StrategyInfo",
    "applicable_strategies",
    "check_strategy",
    "get_strategy",
    "make_strategy",
    "register_strategy",
    "strategy_names",
]


@dataclass(frozen=True)
class StrategyInfo:
    """A registered strategy.

    Attributes:
        name: the name used in scenarios and on the command line.
        cls: the :class:`Strategy` subclass.
        min_redundancy: the degree of redundancy ``n - m`` the arm needs.
        summary: one line saying what it climbs (the class docstring's first line).
    """

    name: str
    cls: type[Strategy]
    min_redundancy: int
    summary: str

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
    _REGISTRY[cls.name] = StrategyInfo(cls.name, cls, int(cls.min_redundancy), doc[0] if doc else "")
    return cls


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
    FTLimits,
):
    register_strategy(_cls)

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


def make_strategy(name: str) -> Strategy:
    """A new instance of the strategy ``name`` (see :func:`get_strategy` for errors)."""
    return get_strategy(name).cls()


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
