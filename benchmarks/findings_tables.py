"""The findings tables of docs/findings.md, from a campaign folder's report.json and results.csv.

Usage::

    python benchmarks/findings_tables.py RUN_DIR [--reference min-norm]

prints, in Markdown: per strategy the completion and recovery counts and rates with their
Wilson 95 % intervals; per pre-specified comparison (``report.json``'s family) the paired
difference in points with its cluster-bootstrap 95 % interval, the cluster sign-flip p raw and
Holm-adjusted, and the McNemar discordant counts, for both endpoints; and the cells lost under
every strategy (by joint). Nothing is computed here that the campaign did not: the numbers are
``report.json``'s, the losses a count over ``results.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ci(ci: list[float]) -> str:
    return f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %"


def _p(p: float) -> str:
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def strategy_table(report: dict[str, Any]) -> list[str]:
    rows = ["| strategy | failure cells | completed | Wilson 95 % | recovered (judged) | Wilson 95 % |", "|---|---|---|---|---|---|"]
    order = sorted(report["strategies"].items(), key=lambda kv: -kv[1]["completion_rate"])
    for name, s in order:
        rows.append(f"| {name} | {s['failure_cells']} | {s['completed']} ({_pct(s['completion_rate'])}) | {_ci(s['ci95'])} | "
                    f"{s['recovered']} of {s['recovery_cells']} ({_pct(s['recovery_rate'])}) | {_ci(s['recovery_ci95'])} |")
    return rows


def _pair_cells(p: dict[str, Any]) -> str:
    e = p["effect"]
    lo, hi = e["ci95"]
    return (f"{100 * e['difference']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}] | {p['a_only']} vs {p['b_only']} | "
            f"{_p(p['cluster_p'])} | {_p(p['cluster_p_holm'])}")


def pair_table(report: dict[str, Any]) -> list[str]:
    fam = report["family"]
    pairs = [p for p in report["pairs"] if p.get("in_family")]
    rows = [f"Family: {fam['rule']}; cluster unit: {report['cluster_unit']}; "
            f"clusters: {pairs[0]['cluster_test']['clusters'] if pairs else 0} "
            f"({pairs[0]['cluster_test']['method'] if pairs else '-'} sign-flip test).", "",
            "| comparison | endpoint | difference, points [cluster-bootstrap 95 %] | discordant cells (a vs b) | cluster p raw | cluster p Holm |",
            "|---|---|---|---|---|---|"]
    for p in sorted(pairs, key=lambda p: p["cluster_p"]):
        rows.append(f"| {p['a']} vs {p['b']} | completion | {_pair_cells(p)} |")
        rows.append(f"| | recovery | {_pair_cells(p['recovery'])} |")
    return rows


def lost_everywhere(run: Path) -> list[str]:
    """Failure cells lost (not completed) under every strategy, by failed joint."""
    by_cell: dict[str, list[bool]] = defaultdict(list)
    joint: dict[str, str] = {}
    with open(run / "results.csv", newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if not row["failed_joints"]:
                continue
            key = row["cell_id"].split("|", 1)[1]  # the cell without its strategy
            by_cell[key].append(row["task_completed"].lower() in ("true", "1"))
            joint[key] = row["failed_joints"]
    lost = [k for k, v in by_cell.items() if not any(v)]
    counts = Counter(joint[k] for k in lost)
    per = Counter(joint.values())
    return [f"Lost under every strategy: {len(lost)} of {len(by_cell)} failure cells; by joint: "
            + ", ".join(f"{j} {counts.get(j, 0)}/{per[j]}" for j in sorted(per)) + "."]


def nominal(run: Path) -> list[str]:
    """The no-failure cells completed, and the pre-failure maximum position error (servo lag)."""
    import numpy as np

    with open(run / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    nom = [r for r in rows if not r["failed_joints"]]
    ok = sum(r["task_completed"].lower() in ("true", "1") for r in nom)
    pre = np.array([float(r["pre_max_position"]) for r in rows if r["failed_joints"] and r["pre_max_position"]])
    return [f"No-failure cells completed: {ok} of {len(nom)}; pre-failure maximum position error over the failure "
            f"cells: median {1e3 * np.median(pre):.2f} mm, 99th percentile {1e3 * np.percentile(pre, 99):.2f} mm, "
            f"largest {1e3 * pre.max():.1f} mm."]


def tolerance_table(report: dict[str, Any], at_mm: tuple[float, ...] = (1.0, 2.0, 5.0, 20.0)) -> list[str]:
    """``report.json``'s tolerance curves (post-failure and post-recovery) at the grid points
    nearest ``at_mm``."""
    curve = report["tolerance_curve"]
    tols = curve["tolerances_m"]
    idx = [min(range(len(tols)), key=lambda i: abs(tols[i] - x / 1e3)) for x in at_mm]
    head = " / ".join(f"{1e3 * tols[i]:.1f}" for i in idx)
    rows = [f"| strategy | post-failure completion at {head} mm | post-recovery at {head} mm |", "|---|---|---|"]
    for name in sorted(curve["post_failure"]):
        pf = " / ".join(f"{100 * curve['post_failure'][name][i]:.1f}" for i in idx)
        pr = " / ".join(f"{100 * curve['post_recovery'][name][i]:.1f}" for i in idx) if "post_recovery" in curve else "-"
        rows.append(f"| {name} | {pf} % | {pr} % |")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a campaign's output folder (report.json, results.csv)")
    args = ap.parse_args(argv)
    report = json.loads((args.run / "report.json").read_text(encoding="utf-8"))
    print("\n".join([*strategy_table(report), "", *pair_table(report), "", *tolerance_table(report), "", *lost_everywhere(args.run), "", *nominal(args.run)]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
