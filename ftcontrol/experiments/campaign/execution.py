"""Campaign execution: one cell (:func:`run_cell`), the local process-pool backend, the
Ray backend, and :func:`run_campaign`, which runs a plan's missing cells into its folder.

Each worker uses one BLAS/OpenMP thread (the matrices are tiny and K workers already fill
K cores); this is set inside the workers, never in the caller's environment.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict
from pathlib import Path
from typing import Any

import ftcontrol
from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign.plan import CampaignPlan, Cell
from ftcontrol.experiments.campaign.report import write_report
from ftcontrol.experiments.campaign.store import (
    METRIC_COLUMNS,
    ResultsWriter,
    flatten_summary,
    prepare_out_dir,
    rewrite_results,
    scan_results,
    write_manifest,
)
from ftcontrol.experiments.campaign.provenance import FolderLock
from ftcontrol.experiments.workers import init_worker, stop_pool
from ftcontrol.io.signals import busy, deferred
from ftcontrol.sim.scenario import Scenario, load_scenario

__all__ = ["BACKENDS", "WORKER_THREAD_ENV", "execute_local", "execute_ray", "run_campaign", "run_cell"]

BACKENDS: tuple[str, ...] = ("local", "ray")
"""Execution backends of :func:`run_campaign`."""

WORKER_THREAD_ENV: dict[str, str] = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Thread-count variables of a worker process (one BLAS thread per worker)."""

OnRow = Callable[[dict[str, Any]], None]


# ---------------------------------------------------------------------------- one cell
_SCENARIO_CACHE: dict[str, Scenario] = {}


def _load_cached(path: str) -> Scenario:
    sc = _SCENARIO_CACHE.get(path)
    if sc is None:
        sc = load_scenario(path)
        _SCENARIO_CACHE[path] = sc
    return sc


def _variants_cached(path: str, tasks: int, seed: int) -> list[Any]:
    """The campaign's task variants, drawn once per process (deterministic in the seed)."""
    from ftcontrol.experiments.campaign.tasks import draw_task_variants

    key = (path, tasks, seed)
    if key not in _VARIANTS:
        _VARIANTS[key] = draw_task_variants(_load_cached(path).with_overrides(failures=[]), tasks, seed)
    return _VARIANTS[key]


_VARIANTS: dict[tuple[str, int, int], list[Any]] = {}


def cell_scenario(scenario_path: str, cell: Cell) -> tuple[Scenario, dict[str, Any]]:
    """The scenario of one cell (its task variant, start and failures applied) and the
    cell's coordinate columns."""
    from ftcontrol.experiments.campaign.tasks import apply_variant

    sc = _load_cached(scenario_path)
    params = ""
    if cell.task >= 0:
        v = _variants_cached(scenario_path, cell.tasks, cell.task_seed)[cell.task]
        sc = apply_variant(sc, v)
        params = json.dumps({k: round(float(x), 6) for k, x in v.params.items()}, separators=(",", ":"), sort_keys=True)
    if cell.start != "scenario":
        init = sc.initial.model_dump()
        base = sc.initial.resolved_mode
        init.update(mode="optimize", optimize_search=cell.start,
                    optimize_from=init.get("optimize_from") or ("q" if base in ("q", "optimize") and init.get("q") else "keyframe"))
        sc = sc.with_overrides(initial=init)
    cols = {"cell_id": cell.cell_id, "strategy": cell.strategy, "failed_joints": "+".join(cell.joints),
            "failure_time": cell.time, "seed": cell.seed, "task": cell.task if cell.task >= 0 else None,
            "start": cell.start, "task_params": params, "mode": cell.mode if cell.joints else "",
            "detection_delay": cell.detection_delay if cell.joints else None}
    return sc.with_overrides(failures=cell.failures(), seed=cell.seed), cols


def run_cell(scenario_path: str, cell: Cell) -> dict[str, Any]:
    """Run one cell (loading the scenario file in this process) and return its csv row.

    A simulation that raises leaves the metrics empty and the message in ``error``; a
    Ctrl-C propagates.
    """
    from ftcontrol.experiments.runner import run_scenario

    row: dict[str, Any] = {"cell_id": cell.cell_id, "strategy": cell.strategy, "failed_joints": "+".join(cell.joints),
                           "failure_time": cell.time, "seed": cell.seed, "start": cell.start}
    try:
        scc, cols = cell_scenario(scenario_path, cell)
        row.update(cols)
        res = run_scenario(scc, strategy=cell.strategy, out_dir=None, log=False)
        row.update(flatten_summary(res.summary))
        row["error"] = ""
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a numerical failure of one cell must not stop the campaign
        row.update({k: None for k in METRIC_COLUMNS})
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    return row


def _run_cell_payload(payload: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """Picklable worker entry point: ``(scenario path, asdict(cell))``."""
    path, c = payload
    with busy():
        return run_cell(path, Cell(**{**c, "joints": tuple(c["joints"])}))


# ---------------------------------------------------------------------------- local backend
def execute_local(path: str, cells: Sequence[Cell], workers: int, on_row: OnRow) -> None:
    """Run ``cells`` of the scenario file ``path`` in this process (``workers == 1``) or in
    ``workers`` spawned processes; ``on_row`` receives each row as it finishes."""
    if workers == 1:
        for c in cells:
            on_row(run_cell(path, c))
        return
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=init_worker,
                               initargs=(os.getpid(),))
    try:
        pending = {pool.submit(_run_cell_payload, (path, asdict(c))) for c in cells}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                on_row(f.result())
    except BaseException:
        stop_pool(pool)  # cancel, SIGTERM the workers, kill the stragglers: back within seconds
        raise
    pool.shutdown(wait=True)


# ---------------------------------------------------------------------------- Ray backend
def _require_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError("install the ray extra: pip install 'ftcontrol[ray]'", field="--backend ray") from None
    return ray


def _ray_runtime_env() -> dict[str, Any]:
    """Worker environment: one BLAS thread, and the folder holding the imported
    ``ftcontrol`` package first on ``PYTHONPATH`` (site-packages for an installed wheel,
    the source tree for a checkout), so that workers import the same code."""
    root = str(Path(ftcontrol.__file__).resolve().parent.parent)
    pp = os.pathsep.join([root, *([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])])
    return {"env_vars": {**WORKER_THREAD_ENV, "PYTHONPATH": pp}}


def execute_ray(path: str, cells: Sequence[Cell], workers: int, address: str | None, on_row: OnRow) -> None:
    """Run ``cells`` as Ray tasks (one CPU each) on the cluster at ``address``, or on a local
    Ray started with ``workers`` CPUs (and shut down afterwards)."""
    ray = _require_ray()
    runtime_env = _ray_runtime_env()
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, runtime_env=runtime_env, log_to_driver=False)
    pending: list[Any] = []
    try:
        remote = ray.remote(num_cpus=1)(_run_cell_payload)
        pending = [remote.remote((path, asdict(c))) for c in cells]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_row(ray.get(ref))
    except BaseException:
        for ref in pending:
            try:
                ray.cancel(ref)
            except Exception:
                pass
        raise
    finally:
        if started:
            ray.shutdown()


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
    writer = ResultsWriter(out / "results.csv")
    total = len(plan.cells)
    if show:
        print(f"{plan.scenario.display_name}: {total} cells ({total - len(todo)} already done), "
              f"{workers} worker(s), backend {backend}; results in {out / 'results.csv'}")
    try:
        with _progress() as bar:
            if not show:
                bar.disable = True
            tid = bar.add_task("", total=total, completed=total - len(todo), already=total - len(todo))

            def on_row(row: dict[str, Any]) -> None:
                writer.write(row)
                bar.advance(tid)
                if row.get("error"):
                    bar.console.print(f"[red]cell {row['cell_id']} failed:[/red] {row['error']}")

            if todo:
                if backend == "ray":
                    execute_ray(str(plan.scenario_path), todo, workers, address, on_row)
                else:
                    execute_local(str(plan.scenario_path), todo, workers, on_row)
    finally:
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
        _require_ray()
    if not resume:
        plan.out_dir.mkdir(parents=True, exist_ok=True)
    elif not plan.out_dir.is_dir():
        raise InputError("nothing to resume: no such folder", field=str(plan.out_dir))
    with FolderLock(plan.out_dir):  # a second campaign or resume on this folder is refused
        todo = prepare_out_dir(plan, resume, show=show)
        write_manifest(plan)
        _execute(plan, todo, workers, backend, address, show)
        with deferred():  # the rows in cell order, and the report, never half-written
            res = plan.out_dir / "results.csv"
            rewrite_results(res, scan_results(res, {c.cell_id for c in plan.cells}).rows)
            write_report(plan.out_dir, show=show)
    return plan.out_dir / "results.csv"
