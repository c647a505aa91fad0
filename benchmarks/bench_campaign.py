"""Campaign throughput (cells per second) with 1 and 2 local worker processes.

Run: ``PYTHONPATH=. python benchmarks/bench_campaign.py [--scenario S] [--workers 1,2] [--times N]``.

Runs the cells of the same campaign (default ``scenarios/campaign_iiwa.toml``, strategies
min-norm and relative-maximin, all 7 joints, ``--times 4`` failure times: 2 x 7 x 4 + 2 =
58 cells) once per worker count, and times the execution stage alone (the cells and
their result rows; the report at the end is serial and is not part of throughput). The
time includes starting the worker processes (forked from this process on Linux; spawned
elsewhere, each then importing MuJoCo, numba and the rest once, about 1.3 s); the "after
start-up" rate counts from the first finished cell to the last.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ftcontrol.experiments.campaign import execute_local, resolve_campaign

ROOT = Path(__file__).resolve().parents[1]


def bench(scenario: Path, workers: int, times: str, strategies: str, root: Path) -> tuple[int, float, float]:
    """Execute the campaign's cells with ``workers`` processes.

    Returns:
        (cells, seconds in all, seconds from the first finished cell to the last).
    """
    plan = resolve_campaign(scenario, strategies=strategies, times=times, out_dir=root / f"w{workers}", quiet=True)
    rows: list[dict[str, object]] = []
    stamps: list[float] = []

    def on_row(row: dict[str, object]) -> None:
        rows.append(row)
        stamps.append(time.perf_counter())

    t0 = time.perf_counter()
    execute_local(str(plan.scenario_path), list(plan.cells), workers, on_row)
    dt = time.perf_counter() - t0
    errors = [r for r in rows if r.get("error")]
    if errors:
        raise SystemExit(f"{len(errors)} cells failed, e.g. {errors[0]['error']}")
    return len(rows), dt, stamps[-1] - stamps[0]


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "campaign_iiwa.toml"))
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts (default 1,2)")
    ap.add_argument("--times", default="4", help="failure times per joint (default 4)")
    ap.add_argument("--strategies", default="min-norm,relative-maximin")
    a = ap.parse_args()
    counts = [int(x) for x in a.workers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        base_steady = None
        for w in counts:
            n, dt, steady = bench(Path(a.scenario), w, a.times, a.strategies, Path(tmp))
            rate = n / dt
            rate_steady = (n - 1) / steady if steady > 0 else float("nan")
            base = base or rate
            base_steady = base_steady or rate_steady
            print(
                f"workers={w}: {n} cells in {dt:.2f} s = {rate:.2f} cells/s (speed-up x{rate / base:.2f}); "
                f"after start-up {rate_steady:.2f} cells/s (speed-up x{rate_steady / base_steady:.2f})"
            )


if __name__ == "__main__":
    main()
