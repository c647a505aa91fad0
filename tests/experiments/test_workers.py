"""Campaign worker pools: forked and spawned workers give the rows of one process, every
worker is running when the pool is handed back, and a stopped campaign leaves no worker
behind; the Ray backend's batches."""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from conftest import write_planar3r_scenario
from ftcontrol.experiments.campaign import TIMING_COLUMNS, execute_local, resolve_campaign
from ftcontrol.experiments.campaign import execution
from ftcontrol.experiments.campaign.plan import CampaignPlan
from ftcontrol.experiments.campaign.ray_backend import batch_sizes
from ftcontrol.experiments.workers import ended, fork_is_safe, start_method, start_pool, stop_pool

LINUX = sys.platform.startswith("linux")
METHODS = [pytest.param("fork", marks=pytest.mark.skipif(not LINUX, reason="fork workers on Linux only")), "spawn"]


def _plan(tmp_path: Path) -> CampaignPlan:
    sc = write_planar3r_scenario(tmp_path, duration=0.8, noise=0.02)
    return resolve_campaign(sc, strategies="min-norm,relative-maximin", times="2", out_dir=tmp_path / "out", quiet=True)


def _key(rows: list[dict[str, Any]]) -> list[list[tuple[str, str]]]:
    """The rows in cell order without their timing fields, floats by ``repr`` (bit-exact)."""
    out = [sorted((k, repr(v)) for k, v in r.items() if k not in TIMING_COLUMNS) for r in rows]
    return sorted(out, key=repr)


@pytest.mark.parametrize("method", METHODS)
def test_worker_pools_give_the_rows_of_one_process(tmp_path: Path, method: str) -> None:
    plan = _plan(tmp_path)
    path, cells = str(plan.scenario_path), list(plan.cells)
    one: list[dict[str, Any]] = []
    two: list[dict[str, Any]] = []
    starts: list[int] = []
    execute_local(path, cells, 1, one.append)
    execute_local(path, cells, 2, two.append, on_start=lambda: starts.append(len(two)), start_method=method)
    assert len(two) == len(cells) and _key(two) == _key(one)
    assert starts == [0]  # called once, before the first row


@pytest.mark.parametrize("method", METHODS)
def test_pool_workers_run_from_the_start_and_end_on_stop(method: str) -> None:
    pool = start_pool(2, method)
    procs = list(pool._processes.values())  # type: ignore[attr-defined]
    assert len(procs) == 2 and not any(ended(p) for p in procs)  # started by start_pool, not by a later submit
    pids = {pool.submit(os.getpid).result(timeout=60) for _ in range(8)}
    assert pids <= {p.pid for p in procs}
    stop_pool(pool)
    assert all(ended(p) for p in procs)
    assert all(p.exitcode != -9 for p in procs if p.exitcode is not None)  # ended by SIGTERM, not killed


@pytest.mark.parametrize("method", METHODS)
def test_stopped_local_campaign_keeps_its_rows_and_ends_every_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, method: str
) -> None:
    plan = _plan(tmp_path)
    procs: list[Any] = []

    def spy(workers: int, how: str | None = None) -> Any:
        pool = start_pool(workers, how)
        procs.extend(pool._processes.values())
        return pool

    monkeypatch.setattr(execution, "start_pool", spy)
    rows: list[dict[str, Any]] = []

    def on_row(row: dict[str, Any]) -> None:
        rows.append(row)
        if len(rows) == 3:
            raise KeyboardInterrupt  # as a Ctrl-C in the campaign process would

    with pytest.raises(KeyboardInterrupt):
        execute_local(str(plan.scenario_path), list(plan.cells), 2, on_row, start_method=method)
    assert len(rows) == 3 and procs
    assert all(ended(p) for p in procs), "every worker process ends"


@pytest.mark.skipif(not LINUX, reason="fork workers on Linux only")
def test_the_cell_run_before_the_fork_is_kept_when_the_pool_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plan = _plan(tmp_path)

    def no_pool(workers: int, how: str | None = None) -> Any:
        raise OSError("no more processes")

    monkeypatch.setattr(execution, "start_pool", no_pool)
    rows: list[dict[str, Any]] = []
    with pytest.raises(OSError, match="no more processes"):
        execute_local(str(plan.scenario_path), list(plan.cells), 2, rows.append, start_method="fork")
    assert [r["cell_id"] for r in rows] == [plan.cells[0].cell_id]


def test_fork_is_refused_while_another_thread_runs() -> None:
    release = threading.Event()
    t = threading.Thread(target=release.wait, daemon=True)
    t.start()
    try:
        assert not fork_is_safe() and start_method() == "spawn"
    finally:
        release.set()
        t.join()


def test_start_pool_rejects_unknown_methods() -> None:
    with pytest.raises(ValueError, match="forkserver"):
        start_pool(1, "forkserver")


@pytest.mark.parametrize("cells,workers", [(1, 1), (3, 2), (170, 2), (1000, 8), (5, 16)])
def test_ray_batches_cover_the_cells_shrinking_to_single_cells(cells: int, workers: int) -> None:
    sizes = batch_sizes(cells, workers)
    assert sum(sizes) == cells and all(n >= 1 for n in sizes)
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    assert len(sizes) >= min(cells, 2 * workers)  # several batches per worker
    assert sizes[0] <= max(1, -(-cells // (2 * workers)))


@pytest.mark.slow
def test_ray_batches_give_the_rows_of_one_process(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from ftcontrol.experiments.campaign import execute_ray

    plan = _plan(tmp_path)
    path, cells = str(plan.scenario_path), list(plan.cells)
    assert max(batch_sizes(len(cells), 2)) > 1  # some batch holds several cells
    one: list[dict[str, Any]] = []
    ray_rows: list[dict[str, Any]] = []
    execute_local(path, cells, 1, one.append)
    execute_ray(path, cells, 2, None, ray_rows.append)
    assert len(ray_rows) == len(cells) and _key(ray_rows) == _key(one)
