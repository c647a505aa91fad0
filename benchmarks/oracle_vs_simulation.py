"""The reachability oracle against dense simulation of the locked arm (issue 25).

A campaign cell is exactly such a simulation: the arm runs under a strategy, joint ``i``
locks at ``t_f``, and ``task_recovered`` says whether the reduced arm followed the rest of
the path. For every failure cell of a finished campaign (its ``results.csv``), this script
simulates the cell's strategy and task variant *without* the failure, reads the joint angles
at ``t_f`` (the configuration the arm had when the joint locked: the run before the failure
is the same), and asks the oracle (:func:`ftcontrol.planning.oracle.lock_survives`) whether
that lock survives. It prints the agreement matrix (oracle verdict x ``task_recovered``) and
every disagreement with its numbers (post-recovery error, the oracle's reason).

Run (after the campaign): ``PYTHONPATH=. python benchmarks/oracle_vs_simulation.py
scenarios/campaign_iiwa.toml RUN/results.csv [--json OUT]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import Counter, defaultdict
from typing import Any

import numpy as np

from ftcontrol.experiments.campaign.cells import cell_scenario
from ftcontrol.experiments.campaign.plan import Cell
from ftcontrol.planning.oracle import build_reach_problem, lock_survives
from ftcontrol.sim.simulation import build_simulation


def _nominal(scenario_path: str, strategy: str, task: int, tasks: int, seed: int) -> tuple[Any, np.ndarray, np.ndarray]:
    """The no-failure run of a cell's group: (simulation, times, joint angles)."""
    cell = Cell.make(strategy, (), None, seed, task=task, tasks=tasks if task >= 0 else 0)
    sc, _ = cell_scenario(scenario_path, cell)
    sim = build_simulation(sc, strategy=strategy)
    rec = sim.run()
    return sim, rec.t[: rec.size].copy(), rec.q[: rec.size].copy()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("results")
    ap.add_argument("--samples", type=int, default=48)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = [r for r in csv.DictReader(open(args.results)) if r["failed_joints"] and "+" not in r["failed_joints"]]
    tasks = max((int(r["task"]) for r in rows if r["task"] not in ("", None)), default=-1) + 1
    groups: dict[tuple[str, int, int], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        groups[(r["strategy"], int(r["task"]) if r["task"] else -1, int(r["seed"]))].append(r)
    matrix: Counter[tuple[bool, str]] = Counter()
    out = []
    for (strategy, task, seed), cells in sorted(groups.items()):
        sim, t, q = _nominal(args.scenario, strategy, task, tasks, seed)
        problem = build_reach_problem(sim.kinematics, sim.path, samples=args.samples, speed=sim.controller.velocity_limits)
        for r in cells:
            tf = float(r["failure_time"])
            qf = np.array([np.interp(tf, t, q[:, j]) for j in range(q.shape[1])])
            joint = sim.kinematics.joint_names.index(r["failed_joints"])
            k = problem.instant(tf)
            v = lock_survives(problem, qf, joint, k)
            matrix[(v.survives, r["task_recovered"])] += 1
            out.append({"cell_id": r["cell_id"], "oracle": v.survives, "reason": v.reason,
                        "first_failing_time": v.first_failing_time, "task_recovered": r["task_recovered"],
                        "post_recovery_max_position": r["post_recovery_max_position"],
                        "lock_peak_position": r["lock_peak_position"]})
        print(f"{strategy} task {task}: {len(cells)} cells", file=sys.stderr)
    print("oracle \\ task_recovered   true  false")
    for verdict in (True, False):
        print(f"survives={str(verdict):5}          {matrix[(verdict, 'true')]:5d} {matrix[(verdict, 'false')]:6d}")
    agree = matrix[(True, "true")] + matrix[(False, "false")]
    judged = sum(v for (o, rec), v in matrix.items() if rec in ("true", "false"))
    print(f"agreement {agree}/{judged} = {agree / max(1, judged):.1%}")
    for d in out:
        if d["oracle"] != (d["task_recovered"] == "true"):
            said = "survives" if d["oracle"] else f"fails ({d['reason']} at {d['first_failing_time']:.2f} s)"
            err = float(d["post_recovery_max_position"] or "nan") * 1e3
            print(f"  {d['cell_id']}: oracle {said}, task_recovered {d['task_recovered']}, "
                  f"post-recovery max error {err:.1f} mm")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"matrix": {f"{o}|{r}": v for (o, r), v in matrix.items()}, "cells": out}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
