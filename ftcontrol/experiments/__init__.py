"""Experiments built on the simulation: one run (:func:`run_scenario`), a comparison of
strategies on one scenario (:func:`compare_strategies`), failure-injection campaigns
(:func:`resolve_campaign`, :func:`run_campaign`, :func:`write_report`) and the paper's
figures (:func:`write_figures`).

Imports flow one way: ``experiments`` may use ``core``, ``control``, ``sim``, ``io`` and
``errors``, never the CLI.
"""

from ftcontrol.experiments.campaign import CampaignPlan, Cell, resolve_campaign, run_campaign, write_report
from ftcontrol.experiments.compare import compare_strategies, summary_row
from ftcontrol.experiments.figures import write_figures
from ftcontrol.experiments.runner import RunResult, run_scenario, summary_of
from ftcontrol.experiments.strategy_choice import parse_strategies, resolve_strategies, select_strategies

__all__ = [
    "CampaignPlan",
    "Cell",
    "RunResult",
    "compare_strategies",
    "parse_strategies",
    "resolve_campaign",
    "resolve_strategies",
    "run_campaign",
    "run_scenario",
    "select_strategies",
    "summary_of",
    "summary_row",
    "write_figures",
    "write_report",
]
