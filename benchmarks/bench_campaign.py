"""Campaign throughput (cells per second) with 1 and 2 local worker processes, the mean
cell time of each strategy, and the five-strategy findings campaign (docs/performance.md).

Run: ``PYTHONPATH=. python benchmarks/bench_campaign.py [--scenario S] [--workers 1,2] [--times N]
[--strategies A,B] [--tasks N] [--task-subset K] [--per-strategy]``.

Default: the cells of the iiwa position campaign (``scenarios/campaign_iiwa.toml``,
strategies min-norm and relative-maximin, all 7 joints, ``--times 4``: 2 x 7 x 4 + 2 = 58
cells) once per worker count, timing the execution stage alone (the cells and their result
rows; the report at the end is serial and is not part of throughput). The time includes
starting the worker processes (forked from this process on Linux; spawned elsewhere, each
then importing MuJoCo, numba and the rest once, about 1.3 s); the "after start-up" rate
counts from the first finished cell to the last.

``--tasks N`` plans the campaign over N drawn task variants (as ``ftcontrol campaign
--tasks N``); ``--task-subset K`` then runs only the cells of the first K variants (a
fraction of the campaign, the same cells as in the whole one) and extrapolates the time of
the whole campaign from its cells/s. ``--per-strategy`` (one worker) also prints each
strategy's mean cell time (the time from one row to the next, summed over the strategy's
cells; wall-clock and this process's CPU time, which other load on a shared machine moves
much less) and its ratio to min-norm's. Every run prints the CPU time of this process and
its workers, and the whole campaign's CPU time shared over the workers. The findings campaign (docs/performance.md) on 2 workers, on
6 of its 36 task variants::

    PYTHONPATH=. python benchmarks/bench_campaign.py --workers 2 --tasks 36 --task-subset 6 --times 4 \\
        --strategies min-norm,manipulability,relative-softmin,relative-maximin,pairwise-maximin
"""

from __future__ import annotations

import argparse
import math
import resource
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

from ftcontrol.experiments.campaign import execute_local, resolve_campaign

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    """CPU seconds of this process and of its ended children (the workers, once joined)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


class Result(NamedTuple):
    """What :func:`bench` measured."""

    cells: int
    total: int
    seconds: float
    steady: float
    cpu: float
    per_wall: dict[str, list[float]]
    per_cpu: dict[str, list[float]]


def bench(scenario: Path, workers: int, times: str, strategies: str, root: Path, *, tasks: int = 0,
          task_subset: int | None = None) -> Result:
    """Execute the campaign's cells (those of the first ``task_subset`` task variants, when
    given) with ``workers`` processes.

    Returns:
        cells run, cells of the whole campaign, seconds in all, seconds from the first
        finished cell to the last, CPU seconds of this process and its workers, and each
        strategy's times from the previous row to its rows (wall-clock and, meaningful
        with one worker, CPU time of this process).
    """
    plan = resolve_campaign(scenario, strategies=strategies, times=times, tasks=tasks, out_dir=root / f"w{workers}",
                            quiet=True)
    # the cells of one strategy, seed, task and start together, by failure time (the order a
    # campaign runs them in): strategies interleaved, so that a slow phase of a shared
    # machine does not fall on one strategy's cells alone, and the same order for every version
    cells = sorted((c for c in plan.cells if task_subset is None or c.task < task_subset),
                   key=lambda c: (c.task, c.start, c.seed, c.strategy, math.inf if c.time is None else c.time, c.cell_id))
    rows: list[dict[str, object]] = []
    stamps: list[float] = []
    cpus: list[float] = []
    per: dict[str, list[float]] = defaultdict(list)
    per_cpu: dict[str, list[float]] = defaultdict(list)

    def on_row(row: dict[str, object]) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        per[str(row["strategy"])].append(now - (stamps[-1] if stamps else t0))
        per_cpu[str(row["strategy"])].append(cpu - (cpus[-1] if cpus else c0))
        rows.append(row)
        stamps.append(now)
        cpus.append(cpu)

    cpu0 = _cpu()
    t0, c0 = time.perf_counter(), time.process_time()
    execute_local(str(plan.scenario_path), cells, workers, on_row)
    dt = time.perf_counter() - t0
    errors = [r for r in rows if r.get("error")]
    if errors:
        raise SystemExit(f"{len(errors)} cells failed, e.g. {errors[0]['error']}")
    return Result(len(rows), len(plan.cells), dt, stamps[-1] - stamps[0], _cpu() - cpu0, per, per_cpu)


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "campaign_iiwa.toml"))
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts (default 1,2)")
    ap.add_argument("--times", default="4", help="failure times per joint (default 4)")
    ap.add_argument("--strategies", default="min-norm,relative-maximin")
    ap.add_argument("--tasks", type=int, default=0, help="task variants of the campaign (default 0)")
    ap.add_argument("--task-subset", type=int, default=None, help="run only the cells of the first K task variants")
    ap.add_argument("--per-strategy", action="store_true", help="print each strategy's mean cell time (1 worker)")
    a = ap.parse_args()
    counts = [int(x) for x in a.workers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        base_steady = None
        for w in counts:
            r = bench(Path(a.scenario), w, a.times, a.strategies, Path(tmp), tasks=a.tasks, task_subset=a.task_subset)
            n, total, dt, steady = r.cells, r.total, r.seconds, r.steady
            rate = n / dt
            rate_steady = (n - 1) / steady if steady > 0 else float("nan")
            base = base or rate
            base_steady = base_steady or rate_steady
            print(
                f"workers={w}: {n} cells in {dt:.2f} s = {rate:.2f} cells/s (speed-up x{rate / base:.2f}); "
                f"after start-up {rate_steady:.2f} cells/s (speed-up x{rate_steady / base_steady:.2f}); "
                f"CPU {r.cpu:.1f} s ({r.cpu / n * 1e3:.1f} ms a cell; {r.cpu / dt:.2f} CPUs busy)"
            )
            if n < total:
                print(f"  the whole campaign, {total} cells, at {rate:.2f} cells/s: {total / rate:.0f} s (extrapolated); "
                      f"its CPU time over {w} worker(s): {total * r.cpu / n / w:.0f} s")
            if a.per_strategy and w == 1:
                for label, per in (("wall-clock", r.per_wall), ("CPU", r.per_cpu)):
                    ref = per.get("min-norm")
                    ref_mean = sum(ref) / len(ref) if ref else float("nan")
                    for s, ts in per.items():
                        mean = sum(ts) / len(ts)
                        print(f"  {s}: {len(ts)} cells, mean cell {mean * 1e3:.1f} ms {label}, x{mean / ref_mean:.2f} min-norm's")


if __name__ == "__main__":
    main()
