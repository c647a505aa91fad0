"""``ftcontrol compare``: one scenario under several redundancy-resolution strategies.

For each strategy the scenario is run once (same start, path and failures); the output
folder (default ``runs/compare-<scenario name>``) receives::

    summary.csv, summary.md          one row per strategy (see TABLE: completion and
                                     recovery side by side)
    <strategy>/run.rrd               Rerun recording (unless --no-log), all with the
                                     application id "ftcontrol" and the recording name
                                     "<scenario> [<strategy>]", so ``rerun */run.rrd``
                                     opens them side by side
    <strategy>/summary.json          the run summary (ftcontrol.io.summary)
    min_r.png, w.png, tracking_error.png
                                     one line per strategy over simulated time, failure
                                     times marked by labelled dashed vertical lines

Strategies the arm cannot use (``pairwise-maximin`` with one degree of redundancy) are
skipped with a note when the strategy list is ``all``, and are an :class:`InputError`
when named explicitly.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.errors import InputError
from ftcontrol.experiments.compare_plots import TABLE, FailureMark, TableColumn, print_compare_table, write_plots
from ftcontrol.experiments.strategy_choice import parse_strategies, resolve_strategies
from ftcontrol.io.atomic import atomic_write_text
from ftcontrol.io.filenames import COMPARE_CSV, COMPARE_MD, MIN_R_PNG, RUN_RRD, SUMMARY_JSON, TRACKING_ERROR_PNG, W_PNG
from ftcontrol.io.summary import csv_value
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.simulation import build_simulation

__all__ = [
    "COLUMNS",
    "TABLE",
    "TableColumn",
    "compare_strategies",
    "parse_strategies",
    "resolve_strategies",
    "summary_row",
]

COLUMNS: tuple[tuple[str, str], ...] = tuple((c.name, c.heading) for c in TABLE)
"""(csv column, human heading) of the comparison table, in order (derived from :data:`TABLE`)."""


# ---------------------------------------------------------------------------- rows
def summary_row(summary: dict[str, Any]) -> dict[str, Any]:
    """One comparison-table row (keys: the csv columns of :data:`COLUMNS`) from a run summary."""
    return {c.name: c.value(summary) for c in TABLE}


def _cell(v: Any) -> str:
    """Human formatting of one table value."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.3e}"
    return str(v)


def _write_tables(out_dir: Path, rows: list[dict[str, Any]], title: str) -> tuple[Path, Path]:
    keys = [k for k, _ in COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for r in rows:
        w.writerow([csv_value(r[k]) for k in keys])
    csv_path = atomic_write_text(out_dir / COMPARE_CSV, buf.getvalue())
    heads = [h for _, h in COLUMNS]
    lines = [f"# {title}", "", "| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_cell(r[k]) for k in keys) + " |")
    md_path = atomic_write_text(out_dir / COMPARE_MD, "\n".join(lines) + "\n")
    return csv_path, md_path


# ---------------------------------------------------------------------------- running
_Payload = tuple[dict[str, Any], str, str, str | None, bool, str]
"""(scenario data, source, strategy, output folder or None, log, recording name)."""
_Result = tuple[dict[str, Any], dict[str, np.ndarray]]
"""(run summary, time series t / min_r / w / pos_err / ori_err)."""


def _run_one(payload: _Payload) -> _Result:
    """Run one strategy (picklable entry point for worker processes)."""
    from ftcontrol.experiments.runner import run_scenario
    from ftcontrol.io.signals import busy

    data, source, strategy, out, log, recording_name = payload
    sc = Scenario.model_validate({**data, "source": source})
    with busy():
        res = run_scenario(sc, strategy=strategy, out_dir=None if out is None else Path(out), log=log,
                           recording_name=recording_name)
    rec = res.record
    k = rec.size
    series = {
        "t": np.asarray(rec.t[:k]), "min_r": np.asarray(rec.min_r[:k]), "w": np.asarray(rec.w[:k]),
        "pos_err": np.asarray(rec.pos_err[:k]), "ori_err": np.asarray(rec.ori_err[:k]),
    }
    return res.summary, series


def compare_strategies(
    scenario: Scenario,
    strategies: Sequence[str] | None,
    out_dir: Path | Callable[[], Path],
    log: bool = True,
    workers: int = 1,
    *,
    show: bool = True,
) -> list[dict[str, Any]]:
    """Run ``scenario`` under each strategy and write the comparison into ``out_dir``.

    Args:
        scenario: the scenario (its own ``[controller].strategy`` is overridden).
        strategies: names to run, or ``None`` for all (skipping the ones the arm cannot
            use, with a printed note). An explicitly named strategy the arm cannot use
            raises :class:`InputError`.
        out_dir: output folder (created), or a function creating it, called once the
            inputs are validated.
        log: write ``<strategy>/run.rrd`` recordings.
        workers: parallel worker processes (forked where safe, else spawned); 1 runs in
            this process.
        show: print the progress bar, the table and the ``rerun`` command.

    Returns:
        The table rows (see :data:`COLUMNS`), in the order of ``strategies``.

    Raises:
        InputError: bad strategy names / scenario; nothing is written in that case.
    """
    if workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    names = resolve_strategies(scenario, strategies, quiet=not show)
    build_simulation(scenario, strategy=names[0])  # the rest of the scenario is valid: nothing written otherwise
    out_dir = Path(out_dir() if callable(out_dir) else out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = scenario.model_dump()
    payloads: dict[str, _Payload] = {
        s: (data, scenario.source, s, str(out_dir / s), log, f"{scenario.display_name} [{s}]") for s in names
    }
    results = _run_all(payloads, workers, show)
    rows = [summary_row(results[s][0]) for s in names]
    title = f"{scenario.display_name}: strategy comparison"
    _write_tables(out_dir, rows, title)
    first = results[names[0]][0]
    failures = [FailureMark(f["joint"], float(f["time"]), float(f["detected_time"])) for f in first["failures"]]
    has_ori = any(np.any(np.isfinite(results[s][1]["ori_err"])) for s in names)
    write_plots(out_dir, {s: results[s][1] for s in names}, failures, scenario.display_name, has_ori,
                {s: results[s][0] for s in names})
    if show:
        print_compare_table(rows, title)
        print(f"wrote {out_dir / COMPARE_CSV}, {out_dir / COMPARE_MD}, {MIN_R_PNG}, {W_PNG}, {TRACKING_ERROR_PNG}, "
              f"and <strategy>/{SUMMARY_JSON} in {out_dir}")
        if log:
            print("open all recordings together: rerun " + " ".join(str(out_dir / s / RUN_RRD) for s in names))
    return rows


def _run_all(payloads: dict[str, _Payload], workers: int, show: bool) -> dict[str, _Result]:
    """Run every payload (in this process, or in ``workers`` worker processes, forked where
    safe: :func:`~ftcontrol.experiments.workers.start_pool`) under a progress bar; results
    keyed by strategy. The pool is started before the bar, whose refresh thread must not
    exist when the workers fork."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ftcontrol.experiments.workers import start_pool, stop_pool

    names = list(payloads)
    results: dict[str, _Result] = {}
    pool = start_pool(min(workers, len(names))) if workers > 1 and len(names) > 1 else None
    try:
        with Progress(TextColumn("[bold]compare"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                      TimeElapsedColumn(), transient=True, disable=not show) as bar:
            tid = bar.add_task("", total=len(names))
            if pool is None:
                for s in names:
                    bar.update(tid, description=s)
                    results[s] = _run_one(payloads[s])
                    bar.advance(tid)
            else:
                futs = {pool.submit(_run_one, payloads[s]): s for s in names}
                for fut in as_completed(futs):
                    results[futs[fut]] = fut.result()
                    bar.update(tid, description=futs[fut])
                    bar.advance(tid)
    except BaseException:
        if pool is not None:
            from ftcontrol.io.outdir import remove_temporaries

            stop_pool(pool)  # each worker writes its partial run, then ends (killed if it takes too long)
            for p in payloads.values():  # a killed worker's half-written summary: never a result
                if p[3] is not None:
                    remove_temporaries(p[3])
        raise
    if pool is not None:
        pool.shutdown(wait=True)
    return results
