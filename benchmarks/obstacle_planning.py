"""Planning time per scenario of the planar obstacle campaign (the research line's setting:
random start and goal among random obstacles, ``scenarios/campaign_planar3r_obstacles.toml``).

For each task variant the campaign draws (``--tasks N --seed S``, the same draw as
``ftcontrol campaign ... --tasks N --seed S``), the ``ft-plan`` simulation is built (the
planner runs then, with the obstacles respected: every planned configuration keeps the
obstacle margin) and its plan's planning time (wall clock, s), score (locks survived) and
the min-norm nominal's score are recorded; then the plan is run (no failure) and the
smallest clearance over the run (MuJoCo's mj_geomDistance on each control step's q) checked
against the margin.

Run: ``PYTHONPATH=. python benchmarks/obstacle_planning.py --tasks 12 --out planning.csv``
(about a minute per variant on a loaded 2-core machine).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

from ftcontrol.experiments import run_scenario
from ftcontrol.experiments.campaign.tasks import apply_variant, draw_task_variants
from ftcontrol.sim.clearance import Clearance
from ftcontrol.sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "campaign_planar3r_obstacles.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(SCENARIO))
    ap.add_argument("--tasks", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="obstacle_planning.csv")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario).with_overrides(failures=[])
    rows = []
    for v in draw_task_variants(sc, args.tasks, args.seed):
        vsc = apply_variant(sc, v)
        res = run_scenario(vsc, strategy="ft-plan", log=False)
        plan = res.simulation.plan
        assert plan is not None
        query = Clearance.for_scenario(vsc)
        row = {"task": v.index, "planning_time_s": round(plan.planning_time, 3), "plan_score": plan.score,
               "nominal_score": plan.nominal_score, "locks": plan.locks,
               "min_clearance_m": round(float(query.many(res.record.q).min()), 5), "margin_m": query.margin,
               "task_completed": res.summary["task_completed"]}
        rows.append(row)
        print(row, flush=True)
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    times = [r["planning_time_s"] for r in rows]
    print(f"planning time per scenario: median {statistics.median(times):.1f} s, min {min(times):.1f} s, "
          f"max {max(times):.1f} s over {len(rows)} scenarios; plan score > nominal in "
          f"{sum(r['plan_score'] > r['nominal_score'] for r in rows)}, = in {sum(r['plan_score'] == r['nominal_score'] for r in rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
