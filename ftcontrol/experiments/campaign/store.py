"""The campaign's files: ``results.csv`` (columns, reading, the row appender) and
``campaign.json`` (the manifest, and the check of an output folder against a plan).

See :mod:`ftcontrol.experiments.campaign` for the formats.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign.plan import CampaignPlan, Cell
from ftcontrol.io.atomic import atomic_write_json, atomic_write_text
from ftcontrol.io.filenames import CAMPAIGN_JSON, RESULTS_CSV
from ftcontrol.io.outdir import open_in_out_dir, read_in_out_dir
from ftcontrol.io.summary import csv_value
from ftcontrol.io.summary_schema import RESULT_COLUMNS, flatten

__all__ = [
    "ALL_COLUMNS",
    "CAMPAIGN_FORMAT",
    "DIVERGED",
    "diverged_error",
    "is_diverged",
    "CHECKSUM_COLUMN",
    "FILE_COLUMNS",
    "ResultsScan",
    "check_resume",
    "manifest_fingerprint",
    "row_checksum",
    "scan_results",
    "CELL_COLUMNS",
    "METRIC_COLUMNS",
    "TIMING_COLUMNS",
    "ResultsWriter",
    "campaign_manifest",
    "flag",
    "flatten_summary",
    "num",
    "plan_fingerprint",
    "prepare_out_dir",
    "read_manifest",
    "read_results",
    "rewrite_results",
    "write_manifest",
]

CAMPAIGN_FORMAT = "ftcontrol.campaign/1"

CELL_COLUMNS: tuple[str, ...] = ("cell_id", "strategy", "failed_joints", "failure_time", "seed", "task", "start", "task_params",
                                  "mode", "detection_delay")
"""Cell coordinates in ``results.csv`` (``failed_joints`` is ``"j1"`` or ``"j1+j3"``, empty
for the no-failure cell; ``failure_time`` in s, empty for the no-failure cell; ``task`` the
task variant's index, empty for the scenario's own task, with ``task_params`` its
parameters as compact JSON; ``start``: ``scenario``, ``local`` or ``global``; ``mode``:
``locked`` or ``free``, empty for the no-failure cell, with ``detection_delay`` in s)."""

METRIC_COLUMNS: tuple[str, ...] = tuple(c.name for c in RESULT_COLUMNS)
"""The run summary's metrics, flattened: the names of
:data:`ftcontrol.io.summary_schema.RESULT_COLUMNS` (derived from the schema's paths)."""

TIMING_COLUMNS: tuple[str, ...] = ("wall_time", "realtime_factor")
"""Columns that depend on the machine's speed (excluded from reproducibility checks)."""

ALL_COLUMNS: tuple[str, ...] = (*CELL_COLUMNS, *METRIC_COLUMNS, "error")
"""The columns of a row's content (the checksum covers them)."""

CHECKSUM_COLUMN = "checksum"
"""Last column of every row: the first 16 hex digits of the SHA-256 of the campaign's
fingerprint (:func:`manifest_fingerprint`) and the row's other cells as written, joined by
``\x1f``; a torn, edited or garbage row does not match, nor does a row of another campaign
(another scenario, model, version or arguments), even with the same cell ids."""

FINGERPRINT_KEYS: tuple[str, ...] = ("format", "scenario_sha256", "model_sha256", "ftcontrol_version", "arguments", "cells")
"""The ``campaign.json`` fields a campaign's fingerprint covers (what its results depend on)."""

FILE_COLUMNS: tuple[str, ...] = (*ALL_COLUMNS, CHECKSUM_COLUMN)
"""The header of ``results.csv``."""


# ---------------------------------------------------------------------------- results.csv
def flatten_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The metrics of a run summary as one flat mapping (keys :data:`METRIC_COLUMNS`):
    :func:`ftcontrol.io.summary_schema.flatten` (``tracking.pre_failure.X`` becomes ``pre_X``,
    ``tracking.post_failure.X`` ``post_X``, ``tracking.post_recovery.X`` ``post_recovery_X``,
    ``lock_transient.peak_X`` ``lock_peak_X``, ``lock_transient.recovery_time``
    ``recovery_time``; ``guaranteed`` is true when every failure locked inside the certified
    ranges of ``ft-limits`` (only the first failure can be: a second one is never certified),
    false when one did not, empty without a certificate or a failure; ``failure_angle`` and
    ``locked_angle`` (rad) are the first failure's; the other scalars keep their names)."""
    return flatten(summary)


DIVERGED = "diverged at t = "
"""How the ``error`` of a row whose simulation diverged begins (other errors begin with the
exception's class name)."""


def diverged_error(time: float, warning: str) -> str:
    """The ``error`` cell of a diverged run: ``diverged at t = 0.04 s (MuJoCo: ...)``."""
    from ftcontrol.sim.divergence import Divergence

    return Divergence(time, warning).message


def is_diverged(row: dict[str, str]) -> bool:
    """Whether a result row's simulation diverged (MuJoCo found its physics unstable)."""
    return (row.get("error") or "").startswith(DIVERGED)


def manifest_fingerprint(manifest: dict[str, Any]) -> str:
    """The fingerprint of a campaign: the first 16 hex digits of the SHA-256 of the
    canonical JSON of its manifest's :data:`FINGERPRINT_KEYS`."""
    key = json.dumps({k: manifest.get(k) for k in FINGERPRINT_KEYS}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(key.encode("utf-8")).hexdigest()[:16]


def _folder_fingerprint(results: Path) -> str:
    """The fingerprint of the campaign whose ``campaign.json`` sits beside ``results``
    ("" without a readable one: no row then matches a campaign's checksum)."""
    try:
        man = json.loads(read_in_out_dir(Path(results).parent / CAMPAIGN_JSON))
    except (OSError, ValueError, RecursionError, InputError):
        return ""
    return manifest_fingerprint(man) if isinstance(man, dict) else ""


def row_checksum(cells: list[str], fingerprint: str = "") -> str:
    """The checksum of a row's written cells in the campaign of ``fingerprint`` (see
    :data:`CHECKSUM_COLUMN`)."""
    return hashlib.sha256("\x1f".join([fingerprint, *cells]).encode("utf-8", "surrogateescape")).hexdigest()[:16]


@dataclass
class ResultsScan:
    """A validated read of ``results.csv``.

    Attributes:
        rows: the valid rows (first of each cell id), in file order.
        damaged: lines that are not a valid row (torn, edited, garbage, wrong width).
        duplicates: valid rows repeating a cell id already read.
        unknown: valid rows of a cell id not in the plan.
        header_ok: the first line is the header.
    """

    rows: list[dict[str, str]]
    damaged: int = 0
    duplicates: int = 0
    unknown: int = 0
    header_ok: bool = True

    @property
    def clean(self) -> bool:
        """No damaged, duplicated or unknown row, and the header in place."""
        return self.header_ok and not (self.damaged or self.duplicates or self.unknown)


def scan_results(path: Path, cell_ids: set[str] | None = None, fingerprint: str | None = None) -> ResultsScan:
    """Read ``results.csv`` line by line, keeping only rows whose checksum matches in the
    campaign of ``fingerprint`` (default: that of the ``campaign.json`` beside it) and, with
    ``cell_ids``, whose cell is in the plan; each cell's first valid row wins. The file is
    never read through a symbolic link (:class:`InputError`)."""
    p = Path(path)
    if not os.path.lexists(p):
        return ResultsScan([], header_ok=False)
    fp = _folder_fingerprint(p) if fingerprint is None else fingerprint
    text = read_in_out_dir(p).decode("utf-8", "surrogateescape")
    lines = text.split("\n")
    torn = lines.pop() if lines else ""  # after the last newline: "" or a torn row
    scan = ResultsScan([], damaged=int(bool(torn.strip())), header_ok=bool(lines) and lines[0] == ",".join(FILE_COLUMNS))
    seen: set[str] = set()
    for line in lines:
        if line == ",".join(FILE_COLUMNS):
            continue
        try:
            cells = next(csv.reader([line]))
        except (csv.Error, StopIteration):
            cells = []
        if len(cells) != len(FILE_COLUMNS) or cells[-1] != row_checksum(cells[:-1], fp):
            scan.damaged += 1 if line.strip() else 0
            continue
        row = dict(zip(ALL_COLUMNS, cells[:-1]))
        cid = row["cell_id"]
        if cell_ids is not None and cid not in cell_ids:
            scan.unknown += 1
        elif cid in seen:
            scan.duplicates += 1
        else:
            seen.add(cid)
            scan.rows.append(row)
    return scan


def read_results(path: Path) -> list[dict[str, str]]:
    """The valid rows of a ``results.csv`` (strings; see :func:`scan_results`)."""
    return scan_results(path).rows


def rewrite_results(path: Path, rows: list[dict[str, str]], fingerprint: str | None = None) -> None:
    """Replace ``results.csv`` atomically by its header and ``rows`` (sorted by cell id),
    checksummed for the campaign of ``fingerprint`` (default: the ``campaign.json`` beside it)."""
    fp = _folder_fingerprint(Path(path)) if fingerprint is None else fingerprint
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FILE_COLUMNS)
    for r in sorted(rows, key=lambda r: r["cell_id"]):
        cells = [r.get(k, "") for k in ALL_COLUMNS]
        w.writerow([*cells, row_checksum(cells, fp)])
    atomic_write_text(path, buf.getvalue())


def num(s: str | None) -> float:
    """A numeric ``results.csv`` cell (NaN when empty)."""
    if s is None or s == "":
        return math.nan
    return float(s)


def flag(s: str | None) -> bool:
    """A boolean ``results.csv`` cell."""
    return s == "true"


class ResultsWriter:
    """Append rows (with their checksum for the campaign of ``fingerprint``, default: the
    ``campaign.json`` beside the file) to ``results.csv``; header written once, each row
    flushed and synced; the file is never opened through a symbolic link. Open it only
    after :func:`prepare_out_dir` (which repairs the file)."""

    def __init__(self, path: Path, fingerprint: str | None = None) -> None:
        self.path = path
        self.fingerprint = _folder_fingerprint(path) if fingerprint is None else fingerprint
        fd = open_in_out_dir(path, os.O_RDWR | os.O_CREAT | os.O_APPEND)
        with os.fdopen(os.dup(fd), "rb") as reader:
            text = reader.read()
        fresh = not text
        if not fresh and not text.endswith(b"\n"):  # a torn last row (killed mid-write): drop it
            os.ftruncate(fd, text.rfind(b"\n") + 1)
        self.fh = os.fdopen(fd, "a", encoding="utf-8", newline="")
        self.w = csv.writer(self.fh, lineterminator="\n")
        if fresh:
            self.w.writerow(FILE_COLUMNS)
            self.fh.flush()

    def write(self, row: dict[str, Any]) -> None:
        cells = [csv_value(row.get(k)) for k in ALL_COLUMNS]
        self.w.writerow([*cells, row_checksum(cells, self.fingerprint)])
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()

# ---------------------------------------------------------------------------- campaign.json
def campaign_manifest(plan: CampaignPlan) -> dict[str, Any]:
    """The ``campaign.json`` content of ``plan`` (with the hashes of the scenario, of the
    model and every file it includes, and the package version)."""
    from ftcontrol import __version__
    from ftcontrol.experiments.campaign.provenance import model_digest

    digest, files = model_digest(plan.scenario.model_path)
    man = {
        "format": CAMPAIGN_FORMAT,
        "scenario": str(plan.scenario_path),
        "scenario_name": plan.scenario.display_name,
        "scenario_sha256": plan.scenario_sha256,
        "model": str(plan.scenario.model_path),
        "model_sha256": digest,
        "model_files": files,
        "ftcontrol_version": __version__,
        "arguments": plan.arguments,
        "joints_of_arm": list(plan.joint_names),
        "cells": len(plan.cells),
        "time_rule": "N -> duration*(k+0.5)/N, k=0..N-1; pairs lock at the same time",
    }
    man["fingerprint"] = manifest_fingerprint(man)
    return man


def write_manifest(plan: CampaignPlan) -> Path:
    """Write ``campaign.json`` into the plan's folder unless it exists; returns its path."""
    path = plan.out_dir / CAMPAIGN_JSON
    if not path.exists():
        atomic_write_json(path, campaign_manifest(plan))
    return path


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The ``campaign.json`` of ``out_dir`` (never read through a link)."""
    man: dict[str, Any] = json.loads(read_in_out_dir(Path(out_dir) / CAMPAIGN_JSON).decode("utf-8"))
    return man


def _check_manifest(plan: CampaignPlan, man: dict[str, Any]) -> None:
    """The folder's campaign is this plan's: same scenario, model files, version, arguments."""
    out = plan.out_dir
    if man.get("scenario_sha256") != plan.scenario_sha256:
        raise InputError(
            f"cannot resume: the results are from another scenario (or it changed since): {man.get('scenario')}",
            field=str(out),
        )
    now = campaign_manifest(plan)
    if man.get("model_sha256") != now["model_sha256"]:
        old_files, new_files = man.get("model_files") or {}, now["model_files"]
        changed = [k for k in sorted(set(old_files) | set(new_files)) if old_files.get(k) != new_files.get(k)]
        raise InputError(f"cannot resume: the model changed since the campaign started "
                         f"({', '.join(changed[:4]) or 'model files'})", field=str(out))
    if man.get("ftcontrol_version") != now["ftcontrol_version"]:
        raise InputError(f"cannot resume: the results were made by ftcontrol {man.get('ftcontrol_version')}, "
                         f"this is {now['ftcontrol_version']}", field=str(out))
    if man.get("arguments") != plan.arguments:
        old, new = man.get("arguments") or {}, plan.arguments
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        raise InputError(f"cannot resume with other arguments (differ: {', '.join(diff)})", field=str(out))


def check_resume(plan: CampaignPlan) -> dict[str, Any]:
    """The plan's folder holds a ``campaign.json`` of this very campaign (read-only check,
    done before anything is written into the folder); returns the manifest.

    Raises:
        InputError: no or an unreadable ``campaign.json`` (or a link), or one from another
        scenario, model, package version or other arguments.
    """
    out = plan.out_dir
    man_path = out / CAMPAIGN_JSON
    if not os.path.lexists(man_path):
        raise InputError("nothing to resume: no campaign.json (run without --resume)", field=str(out))
    try:
        man = json.loads(read_in_out_dir(man_path, field=str(out)).decode("utf-8"))
        if not isinstance(man, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError, RecursionError) as exc:
        raise InputError(f"unreadable campaign.json ({exc})", field=str(out)) from None
    _check_manifest(plan, man)
    return man


def plan_fingerprint(plan: CampaignPlan) -> str:
    """The fingerprint of the plan's campaign (:func:`manifest_fingerprint` of its manifest)."""
    return str(campaign_manifest(plan)["fingerprint"])


def prepare_out_dir(plan: CampaignPlan, resume: bool, *, show: bool = False) -> list[Cell]:
    """Check the output folder against the plan; return the cells still to run.

    On ``resume`` every row of ``results.csv`` is validated (:func:`scan_results`); a file
    with damaged, duplicated or foreign rows or a missing header is rewritten with its
    valid rows only, and the cells without a valid row are run again.

    Raises:
        InputError: existing results without ``resume``; on ``resume``, a missing or
        unreadable ``campaign.json``, or one from another scenario, model, package version
        or other arguments. Nothing is modified in these cases.
    """
    out = plan.out_dir
    man_path, res_path = out / CAMPAIGN_JSON, out / RESULTS_CSV
    existing = os.path.lexists(man_path) or (os.path.lexists(res_path) and res_path.lstat().st_size > 0)
    if not resume:
        if existing:
            raise InputError("already holds campaign results; use --resume or another --out", field=str(out))
        return list(plan.cells)
    check_resume(plan)
    fp = plan_fingerprint(plan)
    scan = scan_results(res_path, {c.cell_id for c in plan.cells}, fp)
    if os.path.lexists(res_path) and not scan.clean:
        if show:
            print(f"{RESULTS_CSV}: kept {len(scan.rows)} valid rows; dropped {scan.damaged} damaged, "
                  f"{scan.duplicates} duplicated, {scan.unknown} unknown"
                  + ("" if scan.header_ok else "; header restored"))
        rewrite_results(res_path, scan.rows, fp)
    done = {r["cell_id"] for r in scan.rows}
    return [c for c in plan.cells if c.cell_id not in done]
