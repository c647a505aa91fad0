"""Campaign throughput (cells per second) with 1 and 2 local worker processes.

Run: ``PYTHONPATH=. python benchmarks/bench_campaign.py [--scenario S] [--workers 1,2] [--times N]``.

Runs the cells of the same campaign (default ``scenarios/campaign_iiwa.toml``, strategies
min-norm and relative-maximin, all 7 joints, ``--times 4`` failure times: 2 x 7 x 4 + 2 =
58 cells) once per worker count, and times the execution stage alone (the cells and
their result rows; the report at the end is serial and is not part of throughput). The
time includes starting the worker processes (each imports MuJoCo once, about 0.5 s).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ftcontrol.campaign import _execute_local, resolve_campaign

ROOT = Path(__file__).resolve().parents[1]


def bench(scenario: Path, workers: int, times: str, strategies: str, root: Path) -> tuple[int, float]:
    """Execute the campaign's cells with ``workers`` processes; return (cells, seconds)."""
    plan = resolve_campaign(scenario, strategies=strategies, times=times, out_dir=root / f"w{workers}", quiet=True)
    rows: list[dict[str, object]] = []
    t0 = time.perf_counter()
    _execute_local(str(plan.scenario_path), list(plan.cells), workers, rows.append)
    dt = time.perf_counter() - t0
    errors = [r for r in rows if r.get("error")]
    if errors:
        raise SystemExit(f"{len(errors)} cells failed, e.g. {errors[0]['error']}")
    return len(rows), dt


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
        for w in counts:
            n, dt = bench(Path(a.scenario), w, a.times, a.strategies, Path(tmp))
            rate = n / dt
            base = base or rate
            print(f"workers={w}: {n} cells in {dt:.2f} s = {rate:.2f} cells/s, speed-up x{rate / base:.2f}")


if __name__ == "__main__":
    main()
