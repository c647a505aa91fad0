"""Redundancy-resolution strategies, one class each with one hook (:meth:`Strategy.qp_terms`),
and the registry that names them.

======================  ===========================================================
``min-norm``            no secondary objective (minimum-norm velocity)
``manipulability``      gradient ascent on ``log w`` (Yoshikawa; scale-invariant form)
``relative-gradient``   gradient ascent on the active ``min_i r_i``
``relative-softmin``    gradient ascent on ``-1/beta log sum exp(-beta r_i)``
``relative-maximin``    epigraph QP on ``min_i r_i`` (``phi_i = r_i``)
``reduced-maximin``     epigraph QP on ``min_i w_i`` (``phi_i = w_i / w``, w frozen)
``weighted-min``        epigraph QP on ``min_i a_i r_i`` (paper eq. 9)
``weighted-sum``        gradient ascent on ``sum_i a_i r_i`` (paper eq. 10)
``pairwise-maximin``    epigraph QP on ``min_{i<j} r_ij`` (two failures; needs ``n - m >= 2``);
                        falls back to ``relative-maximin`` once one degree of redundancy remains
``ft-limits``           certified artificial joint limits until the first failure, with a
                        secondary objective inside them (``ft_secondary``, min-norm by default)
``ft-plan``             tracks a nominal motion planned over the whole path (the most single
                        locks survivable, :mod:`ftcontrol.planning`), then a secondary
                        (``relative-maximin`` by default)
======================  ===========================================================

Each strategy's hook receives a :class:`~ftcontrol.control.state.ControlState` and is called
at every step; the shipped ones also declare their term (:class:`Ascent`, :class:`Epigraph`,
:class:`NoTerm`) so that the compiled back-end can evaluate it. Gradient strategies add ``c = -k g`` (so the null-space part is ``k P g``); epigraph
strategies maximise ``t = phi_min + dt delta`` over the linearised measures, i.e. the rate
``delta`` (1/s) at which the worst case improves, with the objective ``-k delta``; with a
single active constraint this gives the same step ``k g`` as gradient ascent.
"""

from ftcontrol.control.strategies.ascent import (
    AscentStrategy,
    Manipulability,
    MinNorm,
    RelativeGradient,
    RelativeSoftmin,
    WeightedSum,
)
from ftcontrol.control.strategies.base import (
    ASCENT_QUANTITIES,
    EPIGRAPH_QUANTITIES,
    Ascent,
    Epigraph,
    Hook,
    NoTerm,
    Strategy,
    StrategySetup,
    StrategyTerms,
    Term,
    ascent_terms,
    epigraph_terms,
)
from ftcontrol.control.strategies.ftlimits import certified_limit, ft_limits
from ftcontrol.control.strategies.ftplan import PlannedNominal
from ftcontrol.control.strategies.maximin import EpigraphStrategy, PairwiseMaximin, ReducedMaximin, RelativeMaximin, WeightedMin
from ftcontrol.control.strategies.reference import ascent_gradient, epigraph_family, reference_terms
from ftcontrol.control.strategies.registry import (
    STRATEGIES,
    StrategyInfo,
    applicable_strategies,
    check_strategy,
    get_strategy,
    has_secondary_motion,
    make_strategy,
    register_strategy,
    register_strategy_setup,
    strategy_names,
    strategy_setup,
)
from ftcontrol.core.pairs import pair_gradients, pair_relative_gradients

__all__ = [
    "ASCENT_QUANTITIES",
    "EPIGRAPH_QUANTITIES",
    "STRATEGIES",
    "Ascent",
    "AscentStrategy",
    "Epigraph",
    "EpigraphStrategy",
    "Hook",
    "Manipulability",
    "MinNorm",
    "NoTerm",
    "PairwiseMaximin",
    "PlannedNominal",
    "ReducedMaximin",
    "RelativeGradient",
    "RelativeMaximin",
    "RelativeSoftmin",
    "Strategy",
    "StrategyInfo",
    "StrategySetup",
    "StrategyTerms",
    "Term",
    "WeightedMin",
    "WeightedSum",
    "applicable_strategies",
    "ascent_gradient",
    "ascent_terms",
    "certified_limit",
    "check_strategy",
    "epigraph_family",
    "epigraph_terms",
    "ft_limits",
    "get_strategy",
    "has_secondary_motion",
    "make_strategy",
    "pair_gradients",
    "pair_relative_gradients",
    "reference_terms",
    "register_strategy",
    "register_strategy_setup",
    "strategy_names",
    "strategy_setup",
]
