"""Campaign throughput with 1 and 2 local worker processes.

Run: ``PYTHONPATH=. python benchmarks/bench_campaign.py [--workers 1,2] [--times 4]``.

Runs the same campaign (``scenarios/campaign_planar3r.toml``, strategies min-norm and
relative-maximin, all 3 joints, ``--times`` failure times: 2 x 3 x 4 + 2 = 26 cells by
default) once per worker count into a temporary folder, and prints wall time, cells per
second and the speed-up over the first worker count. Workers > 1 include the cost of
spawning the worker processes (each imports MuJoCo and loads the scenario once).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ftcontrol.campaign import read_results, resolve_campaign, run_campaign

ROOT = Path(__file__).resolve().parents[1]


def bench(workers: int, times: str, strategies: str, root: Path) -> tuple[int, float]:
    """Run the campaign with ``workers`` processes; return (cells, seconds)."""
    plan = resolve_campaign(ROOT / "scenarios" / "campaign_planar3r.toml", strategies=strategies, times=times,
                            out_dir=root / f"w{workers}", quiet=True)
    t0 = time.perf_counter()
    run_campaign(plan, workers=workers, show=False)
    dt = time.perf_counter() - t0
    return len(read_results(plan.out_dir / "results.csv")), dt


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts (default 1,2)")
    ap.add_argument("--times", default="4", help="failure times per joint (default 4)")
    ap.add_argument("--strategies", default="min-norm,relative-maximin")
    a = ap.parse_args()
    counts = [int(x) for x in a.workers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        for w in counts:
            n, dt = bench(w, a.times, a.strategies, Path(tmp))
            rate = n / dt
            base = base or rate
            print(f"workers={w}: {n} cells in {dt:.2f} s = {rate:.2f} cells/s, speed-up x{rate / base:.2f}")


if __name__ == "__main__":
    main()
