"""``report.json``: which strategy keeps the task alive after a failure, with statistics a
reviewer accepts (see :mod:`ftcontrol.experiments.campaign.statistics`).

For every strategy, over its failure cells (rows with a failed joint):

* ``diverged`` (and ``diverged_cells`` over all arms, the no-failure cells included): cells
  whose simulation MuJoCo found unstable; they, like cells that raised, are left out of
  every count and rate below;
* ``completed``/``completion_rate``/``ci95``: cells whose task held after the failure
  (``task_completed``), with the Wilson 95 % interval; where rows carry ``task_recovered``
  (within tolerance once ``recovery_window`` has passed), ``recovered``/``recovery_rate``/
  ``recovery_ci95`` over the ``recovery_cells`` that were judged (``recovery_not_judged``:
  cells whose run ended inside the recovery window with the task lost, left out of the rate);
* ``family``: the pre-specified comparisons, fixed by the campaign's design (its strategies,
  starts and modes), not by which arms have rows: every arm against the same arm with the
  reference strategy (``min-norm``; the campaign's first strategy when min-norm is not in
  it), every other start against the first start and every other mode against the first
  mode with the strategy kept (:func:`design_family`), or a family the campaign declares;
* ``cluster_unit``: the unit of replication of the primary tests, a task variant and seed (the
  cells of one variant share its path and start and are not independent);
* ``pairs``: every two arms paired on their common cells (same failed joints, failure time,
  seed and task), family pairs first (``in_family``; ``a`` the arm, ``b`` its reference),
  then the others (exploratory). Primary, cluster level: ``cluster_p`` the two-sided
  sign-flip test over the clusters' summed A - B completion differences (exact up to 16
  clusters, else Monte-Carlo: ``cluster_test`` states the method, count and seed),
  ``cluster_p_holm`` its Holm-Bonferroni adjustment within the family (exploratory pairs:
  over all pairs), and ``effect = {difference, ci95, resamples, seed}`` the paired
  completion-rate difference A - B with its cluster-bootstrap 95 % interval; ``significant``
  is ``cluster_p_holm < 0.05``. Secondary, cell level: ``a_only``/``b_only`` the cells only
  one arm completes, the exact McNemar ``mcnemar_p`` and its Holm adjustment ``holm_p`` (same
  family). ``recovery`` holds the same figures on ``task_recovered`` over the cells judged
  for both arms (Holm within the recovery endpoint);
* ``guaranteed``/``guaranteed_recovered`` (``ft-limits`` rows): the cells whose failure
  locked inside the certified ranges, and how many of them recovered their task;
* arms: a row's strategy, with ``@local``/``@global`` for those starts and, when the
  campaign has free failures (``--modes``), ``/locked`` or ``/free`` (e.g.
  ``relative-maximin/free``); every arm is paired with every other on the same cells;
* ``tolerance_curve``: ``tolerances_m`` (0.5 mm to 50 mm) and, per strategy, the completion rate
  at each tolerance from the post-failure maximum position error (also under ``post_failure``)
  and, where rows carry it, the recovery rate from the post-recovery one (under
  ``post_recovery``, over the cells judged for recovery; a cell whose recovery window covered
  the rest of its run is judged on its post-failure maximum); for pose tasks the orientation
  tolerance stays as in the scenario.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ftcontrol.experiments.campaign.statistics import (
    DEFAULT_TOLERANCES,
    cluster_bootstrap,
    completion_curve,
    mcnemar_exact_p,
    sign_flip_test,
    wilson_interval,
)
from ftcontrol.experiments.campaign.family import REFERENCE_STRATEGY, Family, design_family
from ftcontrol.experiments.campaign.store import flag, is_diverged, num

__all__ = ["REPORT_JSON_FORMAT", "SIGNIFICANCE", "arm_label", "campaign_evaluation", "has_free_rows", "holm_adjusted",
           "significance_lines", "write_tolerance_plot"]

Row = dict[str, str]

REPORT_JSON_FORMAT = "ftcontrol.campaign-report/1"
SIGNIFICANCE = 0.05
"""A paired difference is called significant when its Holm-adjusted cluster-level p is below this."""


def _pair_key(r: Row) -> str:
    """The cell a row belongs to, without its strategy, start and mode (cell ids are
    ``strategy|joints|t=..|s=..[|task=..][|start=..][|mode=free]``)."""
    return "|".join(p for p in r["cell_id"].split("|")[1:] if not p.startswith(("start=", "mode=")))


def arm_label(r: Row, *, with_mode: bool = False) -> str:
    """What a row is an outcome of: its strategy, with ``@local``/``@global`` for those starts
    and, ``with_mode`` (a campaign with free failures), ``/locked`` or ``/free``."""
    start = r.get("start") or "scenario"
    label = r["strategy"] if start == "scenario" else f"{r['strategy']}@{start}"
    return f"{label}/{r.get('mode') or 'locked'}" if with_mode else label


def has_free_rows(rows: Sequence[Row]) -> bool:
    """Whether some row is a free-swinging failure (the arms then carry their mode)."""
    return any(r.get("mode") == "free" for r in rows)


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(k, n) if n else (math.nan, math.nan)
    return {"rate": k / n if n else None, "ci95": [lo, hi] if n else None}


def _orientation_ok(r: Row) -> bool:
    """Orientation within tolerance after the failure (True for tasks without orientation)."""
    tol = num(r.get("orientation_tolerance"))
    mo = num(r.get("post_max_orientation"))
    return not math.isfinite(tol) or not r.get("post_max_orientation") or (math.isfinite(mo) and mo <= tol)


def _strategy_entry(rows: Sequence[Row]) -> dict[str, Any]:
    n = len(rows)
    done = sum(flag(r["task_completed"]) for r in rows)
    c = _rate(done, n)
    entry: dict[str, Any] = {"failure_cells": n, "completed": done, "completion_rate": c["rate"], "ci95": c["ci95"]}
    if rows and "task_recovered" in rows[0]:
        judged = [r for r in rows if r["task_recovered"] in ("true", "false")]
        rec = sum(flag(r["task_recovered"]) for r in judged)
        rr = _rate(rec, len(judged))
        entry.update(recovered=rec, recovery_cells=len(judged), recovery_not_judged=n - len(judged),
                     recovery_rate=rr["rate"], recovery_ci95=rr["ci95"])
    certified = [r for r in rows if r.get("guaranteed")]
    if certified:
        g = [r for r in certified if flag(r["guaranteed"])]
        entry.update(certified_cells=len(certified), guaranteed=len(g),
                     guaranteed_recovered=sum(flag(r.get("task_recovered")) for r in g),
                     guaranteed_completed=sum(flag(r["task_completed"]) for r in g))
    return entry


def _rows_family(by: dict[str, dict[str, Row]]) -> Family:
    """The design family of the arms present (no manifest at hand)."""
    rows = [r for cells in by.values() for r in cells.values()]
    strategies = sorted({r["strategy"] for r in rows}, key=lambda x: (x != REFERENCE_STRATEGY, x))
    starts = sorted({r.get("start") or "scenario" for r in rows}, key=lambda x: (x != "scenario", x))
    modes = sorted({r.get("mode") or "locked" for r in rows}, key=lambda x: (x != "locked", x))
    return design_family(strategies, starts, modes, with_mode=has_free_rows(rows))


def _cluster(pair_key: str) -> str:
    """The cluster of a cell: its task variant and seed."""
    return "|".join(p for p in pair_key.split("|") if p.startswith(("s=", "task=")))


def _endpoint(ra: dict[str, Row], rb: dict[str, Row], column: str) -> dict[str, Any]:
    """The paired figures of two arms on one boolean endpoint over their common cells
    (cells whose ``column`` is judged, true or false, for both)."""
    judged = ("true", "false")
    common = sorted(k for k in set(ra) & set(rb) if ra[k].get(column) in judged and rb[k].get(column) in judged)
    sums: dict[str, float] = defaultdict(float)
    sizes: dict[str, int] = defaultdict(int)
    a_only = b_only = 0
    for k in common:
        d = int(flag(ra[k][column])) - int(flag(rb[k][column]))
        a_only += d > 0
        b_only += d < 0
        sums[_cluster(k)] += d
        sizes[_cluster(k)] += 1
    clusters = sorted(sums)
    test = sign_flip_test([sums[c] for c in clusters])
    eff = cluster_bootstrap([sums[c] for c in clusters], [sizes[c] for c in clusters]) if clusters else None
    return {
        "cells": len(common), "a_only": a_only, "b_only": b_only, "mcnemar_p": mcnemar_exact_p(a_only, b_only),
        "cluster_p": test.p,
        "cluster_test": {"method": test.method, "clusters": test.clusters, "resamples": test.resamples, "seed": test.seed},
        "effect": None if eff is None else {"difference": eff.difference, "ci95": None if eff.ci95 is None else list(eff.ci95),
                                            "resamples": eff.resamples, "seed": eff.seed},
    }


def _adjust(entries: list[dict[str, Any]], in_family: list[bool], untested: int) -> None:
    """Holm within the family for family entries (``untested`` family pairs without rows count
    as p = 1: the family stays the design's), over all entries for the others."""
    fam = [i for i, f in enumerate(in_family) if f]
    every = list(range(len(entries)))
    for group, members in ((True, fam), (False, every)):
        for key, out in (("cluster_p", "cluster_p_holm"), ("mcnemar_p", "holm_p")):
            adj = holm_adjusted([entries[i][key] for i in members] + [1.0] * (untested if group else 0))
            for i, v in zip(members, adj):
                if in_family[i] == group:
                    entries[i][out] = v
    for e in entries:
        e["significant"] = e["cluster_p_holm"] < SIGNIFICANCE


def _pairs(by: dict[str, dict[str, Row]], family: Family) -> list[dict[str, Any]]:
    fam = [(a, b) for a, b in family.pairs if a in by and b in by]
    taken = {frozenset(p) for p in fam}
    rest = [(a, b) for a, b in itertools.combinations(sorted(by), 2) if frozenset((a, b)) not in taken]
    out: list[dict[str, Any]] = []
    rec: list[dict[str, Any]] = []
    with_recovery = any("task_recovered" in r for cells in by.values() for r in cells.values())
    for a, b in fam + rest:
        out.append({"a": a, "b": b, "in_family": (a, b) in fam, **_endpoint(by[a], by[b], "task_completed")})
        if with_recovery:
            rec.append(_endpoint(by[a], by[b], "task_recovered"))
    flags = [p["in_family"] for p in out]
    untested = len(family.pairs) - len(fam)
    _adjust(out, flags, untested)
    if with_recovery:
        _adjust(rec, flags, untested)
        for p, r in zip(out, rec):
            p["recovery"] = r
    return out


def holm_adjusted(pvalues: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (family-wise error over all the pairs compared):
    sorted ascending, ``p_(i) (m - i + 1)`` made non-decreasing, capped at 1."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adj = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adj[i] = running
    return adj


def _recovery_figure(r: Row) -> float | None:
    """A cell's error figure for the post-recovery curve: the post-recovery max position error,
    or, when the recovery window covered the rest of the run, the post-failure one (the
    ``task_recovered`` rule: then recovered if and only if completed)."""
    e = num(r.get("post_recovery_max_position"))
    return e if math.isfinite(e) else num(r.get("post_max_position"))


def _curve(by: dict[str, dict[str, Row]], column: str, tolerances: Sequence[float]) -> dict[str, list[float]]:
    """Per arm, the rate at each tolerance from ``column``'s figure; the post-recovery curve
    over the cells judged for recovery (as ``recovery_rate``)."""
    curves = {}
    recovery = column == "post_recovery_max_position"
    for s, cells in sorted(by.items()):
        rows = [r for r in cells.values() if not recovery or r.get("task_recovered") in ("true", "false")]
        errs = [(_recovery_figure(r) if recovery else num(r.get(column))) if _orientation_ok(r) else None for r in rows]
        curves[s] = completion_curve(errs, tolerances)
    return curves


def campaign_evaluation(rows: Sequence[Row], tolerances: Sequence[float] = DEFAULT_TOLERANCES,
                        family: Family | None = None) -> dict[str, Any]:
    """The ``report.json`` object of a campaign's result rows (module docstring); ``family``:
    the pre-specified comparisons (default: :func:`design_family` of the arms present; the
    report passes the one of the campaign's arguments)."""
    fail = [r for r in rows if r.get("failed_joints") and not r.get("error")]
    with_mode = has_free_rows(fail)
    by: dict[str, dict[str, Row]] = defaultdict(dict)
    for r in fail:
        by[arm_label(r, with_mode=with_mode)][_pair_key(r)] = r
    diverged: dict[str, int] = defaultdict(int)
    for r in rows:
        if is_diverged(r):
            diverged[arm_label(r, with_mode=with_mode)] += 1
    strategies = {s: _strategy_entry(list(by.get(s, {}).values())) for s in sorted(set(by) | set(diverged))}
    for s, e in strategies.items():
        e["diverged"] = diverged.get(s, 0)
    fam = family if family is not None else _rows_family(by)
    report: dict[str, Any] = {
        "format": REPORT_JSON_FORMAT,
        "significance_level": SIGNIFICANCE,
        "diverged_cells": sum(diverged.values()),
        "strategies": strategies,
        "family": {"rule": fam.rule, "pairs": [list(p) for p in fam.pairs]},
        "cluster_unit": "task variant and seed",
        "pairs": _pairs(by, fam),
        "tolerance_curve": {"tolerances_m": list(tolerances), "post_failure": _curve(by, "post_max_position", tolerances)},
    }
    if fail and "post_recovery_max_position" in fail[0]:
        report["tolerance_curve"]["post_recovery"] = _curve(by, "post_recovery_max_position", tolerances)
    # each strategy's curve also at the top level of tolerance_curve (the completion criterion: post-failure)
    report["tolerance_curve"].update(report["tolerance_curve"]["post_failure"])
    return report


def _effect_text(e: dict[str, Any] | None) -> str:
    if e is None:
        return "no paired cell"
    ci = e["ci95"]
    interval = "no interval with one cluster" if ci is None else (
        f"cluster-bootstrap 95 % {100 * ci[0]:+.1f} to {100 * ci[1]:+.1f}")
    return f"{100 * e['difference']:+.1f} points ({interval})"


def _test_text(p: dict[str, Any]) -> str:
    t = p["cluster_test"]
    how = "exact" if t["method"] == "exact" else f"Monte-Carlo, {t['resamples']} sign vectors, seed {t['seed']}"
    return (f"sign-flip over {t['clusters']} cluster(s) ({how}): Holm-adjusted p = {p['cluster_p_holm']:.3g} "
            f"(raw {p['cluster_p']:.3g})")


def _mcnemar_text(p: dict[str, Any], a: str, b: str) -> str:
    return (f"cell level (secondary): {p['a_only']} cells only {a}, {p['b_only']} only {b} of {p['cells']}, "
            f"exact McNemar Holm-adjusted p = {p['holm_p']:.3g} (raw {p['mcnemar_p']:.3g})")


def significance_lines(report: dict[str, Any]) -> list[str]:
    """Markdown bullets: each pair of arms (family first), its completion effect with the
    cluster-bootstrap interval, the cluster-level sign-flip test (primary) and the exact
    McNemar test (secondary); p-values are Holm-adjusted, raw ones labelled raw. First, when
    the clusters are too few for any p below the significance level, a line saying so."""
    lines = []
    fam = [p for p in report["pairs"] if p["in_family"] and p["cluster_test"]["method"] == "exact"]
    if fam:
        n = min(p["cluster_test"]["clusters"] for p in fam)
        floor = 2.0 / 2**n if n else 1.0
        if floor >= SIGNIFICANCE:
            lines += [f"With {n} cluster(s) the smallest two-sided sign-flip p is {floor:.3g}, not below {SIGNIFICANCE}: "
                      "no comparison here can be significant at the cluster level; draw more task variants (`--tasks`).", ""]
    for in_family in (True, False):
        pairs = [p for p in report["pairs"] if p["in_family"] == in_family]
        if not in_family and pairs:
            lines += ["", "Exploratory pairs (outside the family; Holm over all pairs; no claim rests on them):", ""]
        for p in pairs:
            a, b = p["a"], p["b"]
            if p["a_only"] + p["b_only"] == 0:
                lines.append(f"- {a} vs {b}: identical completion on all {p['cells']} common cells (no discordant cell): no difference.")
                continue
            if p["a_only"] == p["b_only"]:
                verdict = "no difference in either direction"
            else:
                better = a if p["effect"]["difference"] > 0 else b
                verdict = (f"{better}'s advantage is {'significant' if p['significant'] else '**not** significant'} "
                           f"at {SIGNIFICANCE} (cluster level, Holm)")
            line = (f"- {a} vs {b}: completion {a} - {b} = {_effect_text(p['effect'])}; {_test_text(p)}; "
                    f"{_mcnemar_text(p, a, b)}: {verdict}.")
            rec = p.get("recovery")  # the pair's recovery figures
            if rec is not None and rec["cells"]:
                line += (f" Recovery: {a} - {b} = {_effect_text(rec['effect'])} over {rec['cells']} judged cells; "
                         f"{_test_text(rec)}; McNemar Holm-adjusted p = {rec['holm_p']:.3g} (raw {rec['mcnemar_p']:.3g}).")
            lines.append(line)
    return lines


def write_tolerance_plot(report: dict[str, Any], path: Path, title: str, tolerance_m: float | None = None) -> Path:
    """The tolerance curves as a PNG, completion and recovery side by side (the two endpoints
    of ``report.md``'s rankings): one line per strategy (distinct styles), the rate against the
    position tolerance (mm, logarithmic) from the post-failure max error (left) and, where rows
    carry it, the post-recovery one (right); the scenario's tolerance marked."""
    from matplotlib.figure import Figure

    from ftcontrol.io.atomic import atomic_path

    tc = report["tolerance_curve"]
    tol_mm = [t * 1e3 for t in tc["tolerances_m"]]
    panels = [("completion", "post-failure max error", "failure cells completed (%)", tc["post_failure"])]
    if tc.get("post_recovery"):
        panels.append(("recovery", "post-recovery max error", "judged failure cells recovered (%)", tc["post_recovery"]))
    fig = Figure(figsize=(6.0 * len(panels) + 1.5, 4.5), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    styles = ["-", "--", "-.", ":"]
    markers = ["o", "s", "^", "D", "v", "P", "X", "*", "h"]
    for ax, (name, which, ylabel, curves) in zip(axes, panels):
        for i, (s, ys) in enumerate(sorted(curves.items())):
            ax.plot(tol_mm, [100 * y for y in ys], linestyle=styles[i % len(styles)], marker=markers[i % len(markers)],
                    markersize=4, label=s)
        ax.set_xscale("log")
        ax.set_ylim(0, 102)  # both panels on the same scale
        ax.set_xlabel("position tolerance (mm)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title}: {name} vs tolerance ({which})", fontsize=10)
        if tolerance_m is not None:
            ax.axvline(tolerance_m * 1e3, color="0.4", linewidth=0.9, linestyle=":",
                       label=f"scenario tolerance {tolerance_m * 1e3:g} mm")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="lower right")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    return path
