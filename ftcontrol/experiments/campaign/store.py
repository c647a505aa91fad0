"""The campaign's files: ``results.csv`` (columns, reading, the row appender) and
``campaign.json`` (the manifest, and the check of an output folder against a plan).

See :mod:`ftcontrol.experiments.campaign` for the formats.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign.plan import CampaignPlan, Cell
from ftcontrol.io.atomic import atomic_write_json
from ftcontrol.io.summary import csv_value

__all__ = [
    "ALL_COLUMNS",
    "CAMPAIGN_FORMAT",
    "CELL_COLUMNS",
    "METRIC_COLUMNS",
    "TIMING_COLUMNS",
    "ResultsWriter",
    "campaign_manifest",
    "flag",
    "flatten_summary",
    "num",
    "prepare_out_dir",
    "read_manifest",
    "read_results",
    "write_manifest",
]

CAMPAIGN_FORMAT = "ftcontrol.campaign/1"

CELL_COLUMNS: tuple[str, ...] = ("cell_id", "strategy", "failed_joints", "failure_time", "seed")
"""Cell coordinates in ``results.csv`` (``failed_joints`` is ``"j1"`` or ``"j1+j3"``, empty
for the no-failure cell; ``failure_time`` in s, empty for the no-failure cell)."""

METRIC_COLUMNS: tuple[str, ...] = (
    "task_completed",
    "pre_rms_position", "pre_max_position", "pre_rms_orientation", "pre_max_orientation",
    "post_rms_position", "post_max_position", "post_rms_orientation", "post_max_orientation",
    "min_r_pre_failure", "min_r_at_failure", "failed_joint_r_at_failure", "failed_joint_w_at_failure",
    "final_min_r", "final_w", "locked_drift_max",
    "slack_solves", "joint_limit_steps", "control_steps",
    "tolerance", "orientation_tolerance", "scale",
    "sim_time", "wall_time", "realtime_factor", "complete",
)
"""The run summary's scalar metrics, flattened (see :func:`flatten_summary`)."""

TIMING_COLUMNS: tuple[str, ...] = ("wall_time", "realtime_factor")
"""Columns that depend on the machine's speed (excluded from reproducibility checks)."""

ALL_COLUMNS: tuple[str, ...] = (*CELL_COLUMNS, *METRIC_COLUMNS, "error")


# ---------------------------------------------------------------------------- results.csv
def flatten_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The scalar metrics of a run summary as one flat mapping (keys :data:`METRIC_COLUMNS`).

    ``tracking.pre_failure.X`` becomes ``pre_X``, ``tracking.post_failure.X`` ``post_X``;
    the other scalars keep their names.
    """
    flat: dict[str, Any] = {}
    for phase, prefix in (("pre_failure", "pre_"), ("post_failure", "post_")):
        for k, v in (summary.get("tracking", {}).get(phase) or {}).items():
            flat[prefix + k] = v
    for k, v in summary.items():
        if k != "seed" and (v is None or isinstance(v, (bool, int, float))):
            flat[k] = v
    return {k: flat.get(k) for k in METRIC_COLUMNS}


def read_results(path: Path) -> list[dict[str, str]]:
    """Rows of a ``results.csv`` (strings; a torn last line without newline is ignored)."""
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(text.splitlines()))
    return [r for r in rows if r.get("cell_id")]


def num(s: str | None) -> float:
    """A numeric ``results.csv`` cell (NaN when empty)."""
    if s is None or s == "":
        return math.nan
    return float(s)


def flag(s: str | None) -> bool:
    """A boolean ``results.csv`` cell."""
    return s == "true"


class ResultsWriter:
    """Append rows to ``results.csv``; header written once, flushed after each row."""

    def __init__(self, path: Path) -> None:
        self.path = path
        fresh = not path.exists() or path.stat().st_size == 0
        if not fresh:
            text = path.read_bytes()
            if not text.endswith(b"\n"):  # a torn last row (killed mid-write): drop it
                with open(path, "r+b") as fh:
                    fh.truncate(text.rfind(b"\n") + 1)
        self.fh = open(path, "a", encoding="utf-8", newline="")
        self.w = csv.writer(self.fh, lineterminator="\n")
        if fresh:
            self.w.writerow(ALL_COLUMNS)
            self.fh.flush()

    def write(self, row: dict[str, Any]) -> None:
        self.w.writerow([csv_value(row.get(k)) for k in ALL_COLUMNS])
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()

# ---------------------------------------------------------------------------- campaign.json
def campaign_manifest(plan: CampaignPlan) -> dict[str, Any]:
    """The ``campaign.json`` content of ``plan``."""
    return {
        "format": CAMPAIGN_FORMAT,
        "scenario": str(plan.scenario_path),
        "scenario_name": plan.scenario.display_name,
        "scenario_sha256": plan.scenario_sha256,
        "arguments": plan.arguments,
        "joints_of_arm": list(plan.joint_names),
        "cells": len(plan.cells),
        "time_rule": "N -> duration*(k+0.5)/N, k=0..N-1; pairs lock at the same time",
    }


def write_manifest(plan: CampaignPlan) -> Path:
    """Write ``campaign.json`` into the plan's folder unless it exists; returns its path."""
    path = plan.out_dir / "campaign.json"
    if not path.exists():
        atomic_write_json(path, campaign_manifest(plan))
    return path


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The ``campaign.json`` of ``out_dir``."""
    return json.loads((Path(out_dir) / "campaign.json").read_text(encoding="utf-8"))


def prepare_out_dir(plan: CampaignPlan, resume: bool) -> list[Cell]:
    """Check the output folder against the plan; return the cells still to run.

    Raises:
        InputError: existing results without ``resume``; on ``resume``, a missing
        ``campaign.json`` or one from another scenario / other arguments. Nothing is
        modified in these cases.
    """
    out = plan.out_dir
    man_path, res_path = out / "campaign.json", out / "results.csv"
    existing = man_path.exists() or (res_path.exists() and res_path.stat().st_size > 0)
    if not resume:
        if existing:
            raise InputError("already holds campaign results; use --resume or another --out", field=str(out))
        return list(plan.cells)
    if not man_path.exists():
        raise InputError("nothing to resume: no campaign.json (run without --resume)", field=str(out))
    try:
        man = json.loads(man_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"unreadable campaign.json ({exc})", field=str(out)) from None
    if man.get("scenario_sha256") != plan.scenario_sha256:
        raise InputError(
            f"cannot resume: the results are from another scenario (or it changed since): {man.get('scenario')}",
            field=str(out),
        )
    if man.get("arguments") != plan.arguments:
        old, new = man.get("arguments") or {}, plan.arguments
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        raise InputError(f"cannot resume with other arguments (differ: {', '.join(diff)})", field=str(out))
    done = {r["cell_id"] for r in read_results(res_path)} if res_path.exists() else set()
    return [c for c in plan.cells if c.cell_id not in done]
