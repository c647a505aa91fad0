"""Which strategies a comparison or a campaign runs: parsed and checked with the strategy
registry (:mod:`ftcontrol.control.strategies`), the one place that knows the names and
the arms each strategy applies to. Nothing here builds a simulation.
"""

from __future__ import annotations

from collections.abc import Sequence

from ftcontrol.control.strategies import check_strategy, get_strategy, strategy_names
from ftcontrol.errors import InputError
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.physics import scenario_kinematics

__all__ = ["parse_strategies", "resolve_strategies", "scenario_redundancy", "select_strategies"]


def parse_strategies(text: str | None, *, field: str = "--strategies") -> list[str] | None:
    """Parse ``--strategies``: ``None``/``"all"`` gives ``None`` (all, skipping the ones
    the arm cannot use), else the comma list (each name checked with the registry).

    Raises:
        InputError: an unknown or repeated name, or an empty list.
    """
    if text is None or text.strip().lower() == "all":
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise InputError(f"empty strategy list; valid: {', '.join(strategy_names())}", field=field)
    for s in names:
        get_strategy(s, field=field)
    if len(set(names)) != len(names):
        raise InputError(f"a strategy is listed twice: {','.join(names)}", field=field)
    return names


def scenario_redundancy(sc: Scenario) -> int:
    """The degree of redundancy ``n - m`` of the scenario's arm and task (loads the model
    only; errors name the scenario file and the ``[model]`` field).

    Raises:
        ScenarioError: the model file does not exist.
        InputError: bad model, site, task or joints (as :func:`build_simulation` reports them).
    """
    _, kin = scenario_kinematics(sc)
    return kin.n - kin.m


def select_strategies(
    strategies: Sequence[str] | None,
    redundancy: int,
    *,
    source: str | None = None,
    field: str = "--strategies",
    quiet: bool = False,
) -> list[str]:
    """The strategies to run on an arm with ``redundancy = n - m``.

    ``strategies=None`` means every registered strategy; those the arm cannot use are
    skipped with a printed note (unless ``quiet``). A strategy named explicitly that the
    arm cannot use is an :class:`InputError`.

    Raises:
        InputError: an unknown name, an explicit strategy that does not apply, or nothing
        left to run.
    """
    explicit = strategies is not None
    names = list(strategy_names()) if strategies is None else list(strategies)
    for s in names:
        get_strategy(s, field=field)
    ok: list[str] = []
    for s in names:
        why = check_strategy(s, redundancy)
        if why is None:
            ok.append(s)
        elif explicit:
            raise InputError(f"strategy {s!r} cannot be used on this arm: {why}", source=source, field=field)
        elif not quiet:
            print(f"note: skipping {s}: {why}")
    if not ok:
        raise InputError("no strategy left to run", field=field)
    return ok


def resolve_strategies(
    sc: Scenario,
    strategies: Sequence[str] | None,
    *,
    field: str = "--strategies",
    quiet: bool = False,
    redundancy: int | None = None,
) -> list[str]:
    """:func:`select_strategies` for the arm of ``sc`` (``redundancy`` computed with
    :func:`scenario_redundancy` unless given)."""
    red = scenario_redundancy(sc) if redundancy is None else int(redundancy)
    return select_strategies(strategies, red, source=sc.source, field=field, quiet=quiet)
