"""``ftcontrol campaign``: failure-injection campaigns over strategies x joints x times.

Modules: :mod:`~.plan` (the grid and the validated plan), :mod:`~.store` (``results.csv``
and ``campaign.json``), :mod:`~.execution` (one cell, the local and Ray backends,
:func:`run_campaign`), :mod:`~.report` (statistics, ranking, ``report.md``) and
:mod:`~.heatmaps` (the PNGs). This package re-exports their public names.

The grid (:func:`plan_cells`)
    every strategy x every failed joint (``--failures 1``) or unordered joint pair
    (``--failures 2``) x every failure time x every seed, plus one no-failure cell per
    strategy and seed. ``--times N`` (an integer literal) means the N times
    ``duration * (k + 0.5) / N``, k = 0..N-1, i.e. the midpoints of N equal slices of the
    path (strictly inside it); ``--times 1.5,3`` (anything with a '.' or a ',') is an
    explicit list of seconds, each within ``[0, end_time)`` (write ``3.0`` for the single
    time 3 s). With ``--failures 2`` both joints of a pair fail at the same instant.
    ``--modes locked,free`` multiplies the failure cells by the failure mode: ``locked``
    (braked at once, detected after ``--detection-delay``, default 0) or ``free`` (the
    actuator gives no torque, the joint swings until detection, default 0.2 s later, where
    its brake engages). Cell ``seed`` = ``--seed`` + seed index; it replaces the
    scenario's ``seed``, which seeds the ``[initial] noise`` perturbation of the start.

Cell ids
    ``<strategy>|<joints or 'none'>|t=<time, 3 decimals, or 'none'>|s=<seed>``, then
    ``|task=..``, ``|start=..`` and ``|mode=free`` where they apply (a locked-only
    campaign keeps its ids); stable
    across runs and used as the sort key of every report.

Output folder (default ``runs/campaign-<scenario name>``)
    ``campaign.json``  scenario path, SHA-256 of its bytes, the resolved arguments
    (strategies, joints, times, failures, seed, seeds) and the cell count. ``--workers``,
    ``--backend`` and ``--address`` are not part of it: they do not change the results.
    ``results.csv``    one row per finished cell, appended (and flushed) as cells finish:
    :data:`CELL_COLUMNS` then :data:`METRIC_COLUMNS` (the run summary's scalars,
    flattened: ``tracking.pre_failure.rms_position`` -> ``pre_rms_position``...; metres,
    radians, seconds as in :mod:`ftcontrol.io.summary`), then ``error`` (empty unless the
    cell's simulation raised). Columns :data:`TIMING_COLUMNS` depend on the machine;
    all others are identical whatever the number of workers or the backend.
    ``report.md`` and ``heatmap_<strategy>.png`` (:func:`write_report`).

Without ``--resume`` an existing ``results.csv`` / ``campaign.json`` is never
overwritten; ``--resume`` checks that the scenario bytes and the arguments are the same
and runs only the missing cells.
"""

from __future__ import annotations

from ftcontrol.experiments.campaign.execution import BACKENDS, execute_local, execute_ray, run_campaign, run_cell
from ftcontrol.experiments.campaign.heatmaps import write_heatmap
from ftcontrol.experiments.campaign.plan import CampaignPlan, Cell, parse_times, plan_cells, resolve_campaign
from ftcontrol.experiments.campaign.report import REPORT_HEADINGS, rank_strategies, sign_test_p, write_report
from ftcontrol.experiments.campaign.store import (
    CAMPAIGN_FORMAT,
    CELL_COLUMNS,
    METRIC_COLUMNS,
    TIMING_COLUMNS,
    campaign_manifest,
    flatten_summary,
    read_results,
)

__all__ = [
    "BACKENDS",
    "CAMPAIGN_FORMAT",
    "CELL_COLUMNS",
    "METRIC_COLUMNS",
    "REPORT_HEADINGS",
    "TIMING_COLUMNS",
    "CampaignPlan",
    "Cell",
    "campaign_manifest",
    "execute_local",
    "execute_ray",
    "flatten_summary",
    "parse_times",
    "plan_cells",
    "rank_strategies",
    "read_results",
    "resolve_campaign",
    "run_campaign",
    "run_cell",
    "sign_test_p",
    "write_heatmap",
    "write_report",
]
