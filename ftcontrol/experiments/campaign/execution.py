"""Campaign execution: the local process-pool backend (:func:`execute_local`), and
:func:`run_campaign`, which runs a plan's missing cells into its folder with either backend
(one cell: :mod:`~ftcontrol.experiments.campaign.cells`; Ray:
:mod:`~ftcontrol.experiments.campaign.ray_backend`).

Each worker uses one BLAS/OpenMP thread (the matrices are tiny and K workers already fill
K cores); this is set inside the workers, never in the caller's environment.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign.cells import cell_scenario, run_cell, run_cell_payload, sharing_order
from ftcontrol.experiments.campaign.plan import CampaignPlan, Cell
from ftcontrol.experiments.campaign.ray_backend import WORKER_THREAD_ENV, execute_ray, require_ray
from ftcontrol.experiments.campaign.report import write_report
from ftcontrol.experiments.campaign.store import (
    ResultsWriter,
    check_resume,
    plan_fingerprint,
    prepare_out_dir,
    rewrite_results,
    scan_results,
    write_manifest,
)
from ftcontrol.experiments.workers import start_method as workers_start_method
from ftcontrol.experiments.workers import start_pool, stop_pool
from ftcontrol.io.filenames import RESULTS_CSV
from ftcontrol.io.outdir import locked
from ftcontrol.io.signals import deferred

__all__ = ["BACKENDS", "WORKER_THREAD_ENV", "cell_scenario", "execute_local", "execute_ray", "run_campaign", "run_cell"]

BACKENDS: tuple[str, ...] = ("local", "ray")
"""Execution backends of :func:`run_campaign`."""

OnRow = Callable[[dict[str, Any]], None]


# ---------------------------------------------------------------------------- local backend
def execute_local(path: str, cells: Sequence[Cell], workers: int, on_row: OnRow, *,
                  on_start: Callable[[], None] | None = None, start_method: str | None = None) -> None:
    """Run ``cells`` of the scenario file ``path`` in this process (``workers == 1``) or in
    ``workers`` worker processes; ``on_row`` receives each row as it finishes.

    Workers are forked from this process where that is safe (Linux, no other thread
    running: :func:`~ftcontrol.experiments.workers.start_method`; or ``start_method``), after
    this process has run the first cell itself: every worker then starts with the imports,
    compiled kernels and caches of a warm process (a cold caller pays that warm-up once, as
    a one-worker campaign does) instead of ~1.3 s of its own. Otherwise they are spawned.
    ``on_start`` is called once the workers are running and before the first row: a progress
    display starts its refresh thread there, so that no thread exists when the pool forks.
    The cells run in :func:`~ftcontrol.experiments.campaign.cells.sharing_order` (a worker
    that runs the cells of one group in turn shares their simulation up to each failure);
    the rows come in that order with one worker, as they finish with several.
    """
    cells = sharing_order(cells)
    if workers == 1 or len(cells) < 2:
        if on_start is not None:
            on_start()
        for c in cells:
            on_row(run_cell(path, c))
        return
    method = start_method or workers_start_method()
    first = run_cell(path, cells.pop(0)) if method == "fork" else None  # warms this process for the fork
    pool = None
    try:
        pool = start_pool(min(workers, len(cells)), method)
        if on_start is not None:
            on_start()
        if first is not None:
            row, first = first, None
            on_row(row)
        futures = [pool.submit(run_cell_payload, (path, asdict(c))) for c in cells]
        for f in as_completed(futures):  # one waiter for all (a wait() per row would re-register on every future)
            on_row(f.result())
    except BaseException:
        if pool is not None:
            stop_pool(pool)  # cancel, SIGTERM the workers, kill the stragglers: back within seconds
        if first is not None:
            on_row(first)  # the cell run here is kept even if the pool never started
        raise
    pool.shutdown(wait=True)


# ---------------------------------------------------------------------------- a campaign
def _progress() -> Any:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    class _Rate(TextColumn):
        def render(self, task: Any) -> Any:  # type: ignore[override]
            from rich.text import Text

            el = task.elapsed or 0.0
            done = task.completed - task.fields.get("already", 0)  # this session's cells (a resume starts > 0)
            return Text(f"{done / el:.2f} cells/s" if el > 0 and done > 0 else "- cells/s")

    return Progress(TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(), _Rate(""), TimeElapsedColumn(),
                    TextColumn("eta"), TimeRemainingColumn(), transient=False)


def _check_options(workers: int, backend: str) -> None:
    if workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}", field="--backend")


def _execute(plan: CampaignPlan, todo: list[Cell], workers: int, backend: str, address: str | None,
             show: bool) -> None:
    """Run ``todo`` with a progress bar, appending each row to ``results.csv`` as it comes."""
    out = plan.out_dir
    writer = ResultsWriter(out / RESULTS_CSV, plan_fingerprint(plan))
    total = len(plan.cells)
    if show:
        print(f"{plan.scenario.display_name}: {total} cells ({total - len(todo)} already done), "
              f"{workers} worker(s), backend {backend}; results in {out / RESULTS_CSV}")
    bar = _progress()
    bar.disable = not show
    try:
        tid = bar.add_task("", total=total, completed=total - len(todo), already=total - len(todo))

        def on_row(row: dict[str, Any]) -> None:
            writer.write(row)
            bar.advance(tid)
            if row.get("error"):
                bar.console.print(f"[red]cell {row['cell_id']} failed:[/red] {row['error']}")

        # the bar (and its refresh thread) starts once the workers run: never a thread at a fork
        if backend == "ray" and todo:
            execute_ray(str(plan.scenario_path), todo, workers, address, on_row, on_start=bar.start)
        elif todo:
            execute_local(str(plan.scenario_path), todo, workers, on_row, on_start=bar.start)
        else:
            bar.start()
    finally:
        bar.stop()
        writer.close()


def run_campaign(
    plan: CampaignPlan,
    *,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    show: bool = True,
) -> Path:
    """Run the plan's missing cells, appending to ``results.csv``, then write the report.

    A Ctrl-C propagates as :class:`KeyboardInterrupt`; the rows finished so far stay in
    ``results.csv`` (continue with ``resume=True``).

    Returns:
        ``results.csv``'s path.

    Raises:
        InputError: see :func:`~ftcontrol.experiments.campaign.store.prepare_out_dir`;
        ``backend="ray"`` without Ray installed.
    """
    _check_options(workers, backend)
    if backend == "ray":
        require_ray()
    if not resume:
        plan.out_dir.mkdir(parents=True, exist_ok=True)
    elif not plan.out_dir.is_dir():
        raise InputError("nothing to resume: no such folder", field=str(plan.out_dir))
    else:
        check_resume(plan)  # a foreign folder is refused before anything (a lock file) is written into it
    with locked(plan.out_dir):  # the command's lock, or taken now: a second writer on this folder is refused
        todo = prepare_out_dir(plan, resume, show=show)
        write_manifest(plan)
        _execute(plan, todo, workers, backend, address, show)
        with deferred():  # the rows in cell order, and the report, never half-written
            res = plan.out_dir / RESULTS_CSV
            fp = plan_fingerprint(plan)
            rewrite_results(res, scan_results(res, {c.cell_id for c in plan.cells}, fp).rows, fp)
            write_report(plan.out_dir, show=show)
    return plan.out_dir / RESULTS_CSV
