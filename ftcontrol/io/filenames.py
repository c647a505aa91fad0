"""Every name ftcontrol gives a file in an output folder, in one place.

Each constant is registered by :func:`_name` as it is defined, so adding an output file is
one line here (``RISK_JSON = _name("risk.json")``): the writers use the constant, and
:data:`OUTPUT_NAMES` (what ``--force`` may clear, :mod:`ftcontrol.io.outdir`) includes it
at once. Names with a variable part (the campaign's heat maps) are a pattern and a function.
"""

from __future__ import annotations

import re

__all__ = [
    "CAMPAIGN_JSON", "COMPARE_CSV", "COMPARE_MD", "FIG3_PNG", "FIG4_PNG", "HEATMAP_PATTERN", "LOCK_NAME", "MARKER",
    "MIN_R_PNG", "OUTPUT_NAMES", "PARTIAL_RRD", "PLANAR_GRID_CSV", "PLAN_JSON", "REPORT_JSON", "RISK_JSON", "RISK_PNG", "REPORT_MD", "RESULTS_CSV",
    "RUN_NAMES", "RUN_RRD", "SUMMARY_JSON", "TOLERANCE_CURVE_PNG", "TRACKING_ERROR_PNG", "W_PNG", "heatmap_name",
]

_OUTPUT: list[str] = []
_RUN: list[str] = []


def _name(name: str, *, run: bool = False) -> str:
    """Register ``name`` as one ftcontrol writes (``run``: also in a run's own folder, e.g. a
    comparison's ``<strategy>/``) and return it."""
    _OUTPUT.append(name)
    if run:
        _RUN.append(name)
    return name


MARKER = _name(".ftcontrol-output")
"""Empty file marking a folder written by ftcontrol (``--force`` clears only such folders)."""
LOCK_NAME = _name(".lock")
"""The lock file every writing command holds in its output folder."""

# ftcontrol run (and each strategy's folder of ftcontrol compare)
RUN_RRD = _name("run.rrd", run=True)
PARTIAL_RRD = _name("run.partial.rrd", run=True)
"""The recording while the run is being written (renamed to :data:`RUN_RRD` at the end)."""
SUMMARY_JSON = _name("summary.json", run=True)

# ftcontrol compare
COMPARE_CSV = _name("summary.csv")
COMPARE_MD = _name("summary.md")
MIN_R_PNG = _name("min_r.png")
W_PNG = _name("w.png")
TRACKING_ERROR_PNG = _name("tracking_error.png")

# ftcontrol campaign
RESULTS_CSV = _name("results.csv")
CAMPAIGN_JSON = _name("campaign.json")
REPORT_MD = _name("report.md")
REPORT_JSON = _name("report.json")
TOLERANCE_CURVE_PNG = _name("tolerance_curve.png")

# ftcontrol figures
FIG3_PNG = _name("fig3_min_reduced_manipulability.png")
FIG4_PNG = _name("fig4_min_relative_manipulability.png")
PLANAR_GRID_CSV = _name("planar3r_grid.csv")

# ftcontrol plan
PLAN_JSON = _name("plan.json")

# ftcontrol risk
RISK_JSON = _name("risk.json")
RISK_PNG = _name("risk_map.png")

HEATMAP_PATTERN = re.compile(r"heatmap_[A-Za-z0-9._+=@-]+\.png")
"""A campaign's heat maps, one per arm (:func:`heatmap_name`)."""


def heatmap_name(arm: str) -> str:
    """The heat map file of a campaign arm (``heatmap_<arm>.png``, ``/`` written ``_``)."""
    return f"heatmap_{arm.replace('/', '_')}.png"


RUN_NAMES: frozenset[str] = frozenset(_RUN)
"""The files of one run (``ftcontrol run``'s folder; a comparison's ``<strategy>/`` folders)."""
OUTPUT_NAMES: frozenset[str] = frozenset(_OUTPUT)
"""Names ftcontrol writes into an output folder (besides :func:`heatmap_name` files and the
per-strategy sub-folders)."""
