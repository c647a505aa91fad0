"""Run a small failure-injection campaign and load ``results.csv`` into a table.

Run: ``python examples/small_campaign.py [OUT_DIR]``: two strategies x the planar 3R's
three joints x one failure time (+ one no-failure run each), in this process; then the
rows are read with pyarrow (a dependency of ftcontrol) and grouped per strategy.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.csv as pacsv

from ftcontrol.experiments import resolve_campaign, run_campaign
from ftcontrol.resources import shipped_scenario


def main(out: Path) -> None:
    plan = resolve_campaign(shipped_scenario("campaign_planar3r"), strategies="min-norm,relative-maximin",
                            times="1.5", out_dir=out, quiet=True)
    results = run_campaign(plan, workers=1, show=False)
    table = pacsv.read_csv(results)
    print(f"{table.num_rows} cells, columns: {', '.join(table.column_names[:8])}, ...")
    for strategy in ("min-norm", "relative-maximin"):
        rows = table.filter(pc.and_(pc.equal(table["strategy"], strategy), pc.is_valid(table["failure_time"])))
        err = pc.multiply(rows["post_max_position"], 1e3)
        print(f"{strategy:>17}: {rows.num_rows} failure cells, worst post-failure error {pc.max(err).as_py():.2f} mm, "
              f"failed joints {rows['failed_joints'].to_pylist()}")
    print("report:", out / "report.md")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ftcontrol-campaign-")))
