"""The campaign report: per-strategy statistics (completion and recovery side by side), the
rankings by both endpoints with descriptive comparisons of neighbours, the pre-specified
paired comparisons (cluster level, see :mod:`~ftcontrol.experiments.campaign.evaluation`) and
``report.md`` (:func:`write_report`)."""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.experiments.campaign.evaluation import (
    arm_label,
    campaign_evaluation,
    has_free_rows,
    significance_lines,
    write_tolerance_plot,
)
from ftcontrol.experiments.campaign.family import Family, design_family
from ftcontrol.experiments.campaign.heatmaps import cell_coordinates, heatmap_grid, shared_scale, write_heatmap
from ftcontrol.experiments.campaign.statistics import mcnemar_exact_p
from ftcontrol.experiments.campaign.store import flag, is_diverged, num, read_manifest, read_results
from ftcontrol.io.atomic import atomic_write_text
from ftcontrol.io.filenames import REPORT_JSON, REPORT_MD, RESULTS_CSV, TOLERANCE_CURVE_PNG, heatmap_name

__all__ = ["REPORT_HEADINGS", "campaign_family", "rank_strategies", "sign_test_p", "strategy_stats", "write_report"]

Row = dict[str, str]


# ---------------------------------------------------------------------------- statistics
def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value for ``wins`` vs ``losses`` (ties dropped): the same
    binomial test as the exact McNemar test on discordant counts."""
    return mcnemar_exact_p(wins, losses)


def _percentile(vals: Sequence[float], q: float) -> float:
    v = [x for x in vals if math.isfinite(x)]
    return float(np.percentile(v, q)) if v else math.nan


@dataclass
class StrategyStats:
    """One row of the per-strategy table (see :data:`REPORT_HEADINGS`)."""

    strategy: str
    failure_cells: int
    completion_rate: float
    recovery_rate: float
    nominal_completion_rate: float
    median_post_max_mm: float
    p95_post_max_mm: float
    median_r: float
    worst_r: float
    worst_w: float
    median_min_r: float
    joint_limit_steps: int
    slack_solves: int
    errors: int


def strategy_stats(strategy: str, rows: list[dict[str, str]]) -> StrategyStats:
    """The statistics of one strategy's rows."""
    fr = [r for r in rows if r["failed_joints"]]
    nf = [r for r in rows if not r["failed_joints"]]
    post = [num(r["post_max_position"]) * 1e3 for r in fr]
    rs = [x for x in (num(r["failed_joint_r_at_failure"]) for r in fr) if math.isfinite(x)]
    ws = [x for x in (num(r["failed_joint_w_at_failure"]) for r in fr) if math.isfinite(x)]
    mins = [x for x in (num(r.get("min_r_at_failure", "")) for r in fr) if math.isfinite(x)]
    judged = [r for r in fr if r.get("task_recovered") in ("true", "false")]  # "": not judged
    return StrategyStats(
        strategy=strategy,
        failure_cells=len(fr),
        completion_rate=sum(flag(r["task_completed"]) for r in fr) / len(fr) if fr else math.nan,
        recovery_rate=sum(flag(r["task_recovered"]) for r in judged) / len(judged) if judged else math.nan,
        nominal_completion_rate=sum(flag(r["task_completed"]) for r in nf) / len(nf) if nf else math.nan,
        median_post_max_mm=_percentile(post, 50),
        p95_post_max_mm=_percentile(post, 95),
        median_r=_percentile(rs, 50),
        worst_r=min(rs) if rs else math.nan,
        worst_w=min(ws) if ws else math.nan,
        median_min_r=_percentile(mins, 50),
        joint_limit_steps=int(sum(num(r["joint_limit_steps"]) for r in rows if r["joint_limit_steps"])),
        slack_solves=int(sum(num(r["slack_solves"]) for r in rows if r["slack_solves"])),
        errors=sum(1 for r in rows if r.get("error")),
    )


def _run_key(r: dict[str, str]) -> tuple[int, float]:
    """Sort key of a run: completed first, then smaller post-failure max error (inf if missing)."""
    e = num(r["post_max_position"])
    return (0 if flag(r["task_completed"]) else 1, e if math.isfinite(e) else math.inf)

# ---------------------------------------------------------------------------- pairs
Cell = tuple[str, str, str]


def _by_cell(rows: Sequence[Row]) -> dict[Cell, list[Row]]:
    """A strategy's failure rows grouped by (failed joints, failure time, task variant): the
    rows of one group differ only in their seed (task variants are never pooled)."""
    out: dict[Cell, list[Row]] = defaultdict(list)
    for r in rows:
        if r["failed_joints"]:
            task = next((p for p in r["cell_id"].split("|") if p.startswith("task=")), "")
            out[(*cell_coordinates(r), task)].append(r)
    return out


def _paired_counts(ca: dict[Cell, list[Row]], cb: dict[Cell, list[Row]], common: Sequence[Cell]) -> tuple[int, int, int]:
    """(wins, losses, ties) of A over B, cell by cell (on each cell's seed-mean run key)."""
    wins = losses = ties = 0
    for c in common:
        ka = (statistics.fmean(_run_key(r)[0] for r in ca[c]), statistics.fmean(_run_key(r)[1] for r in ca[c]))
        kb = (statistics.fmean(_run_key(r)[0] for r in cb[c]), statistics.fmean(_run_key(r)[1] for r in cb[c]))
        if ka[0] != kb[0]:
            wins, losses = (wins + 1, losses) if ka[0] < kb[0] else (wins, losses + 1)
        elif abs(ka[1] - kb[1]) <= 1e-9 or not (math.isfinite(ka[1]) and math.isfinite(kb[1])):
            ties += 1
        elif ka[1] < kb[1]:
            wins += 1
        else:
            losses += 1
    return wins, losses, ties


def _seed_spread(ca: dict[Cell, list[Row]], cb: dict[Cell, list[Row]], common: Sequence[Cell]) -> tuple[str, str, float, float]:
    """(metric, unit, mean A - B difference, its standard error from the seed-to-seed spread)
    on the completion rate if it differs, else on the post-failure max error."""
    comp_a = [statistics.fmean(1.0 - _run_key(r)[0] for r in ca[c]) for c in common]
    comp_b = [statistics.fmean(1.0 - _run_key(r)[0] for r in cb[c]) for c in common]
    fa: Callable[[Row], float]
    if statistics.fmean(comp_a) != statistics.fmean(comp_b):
        metric, fa, unit = "completion rate", (lambda r: 1.0 - _run_key(r)[0]), ""
    else:
        metric, fa, unit = "post-failure max error", (lambda r: num(r["post_max_position"]) * 1e3), " mm"
    diffs, var = [], 0.0
    for c in common:
        xa = [fa(r) for r in ca[c]]
        xb = [fa(r) for r in cb[c]]
        diffs.append(statistics.fmean(xa) - statistics.fmean(xb))
        va = statistics.variance(xa) / len(xa) if len(xa) > 1 else 0.0
        vb = statistics.variance(xb) / len(xb) if len(xb) > 1 else 0.0
        var += va + vb
    return metric, unit, statistics.fmean(diffs), math.sqrt(var) / len(common)


def _compare_pair(a: str, b: str, by: dict[str, list[Row]], seeds: int) -> str:
    """One descriptive sentence on neighbours in the ranking: cell-by-cell wins with the raw
    (unadjusted, cell-level) sign test and, with several seeds, the difference against the
    seed-to-seed (run-to-run) spread of each cell. No claim rests on it: the pre-specified
    cluster-level tests are under 'Paired comparisons'."""
    ca, cb = _by_cell(by[a]), _by_cell(by[b])
    common = sorted(set(ca) & set(cb))
    if not common:
        return f"**{a}** vs **{b}**: no common failure cells to compare."
    wins, losses, ties = _paired_counts(ca, cb, common)
    p = sign_test_p(wins, losses)
    paired = (f"{a} beats {b} in {wins} of {len(common)} failure cells ({losses} losses, {ties} ties; "
              f"better = completed, then smaller post-failure max error); raw cell-level sign test p = {p:.3g} "
              "(cells of one task variant are not independent: descriptive only)")
    if seeds <= 1:
        return f"**{a}** vs **{b}**: {paired}; one seed per cell, so no run-to-run spread is measured."
    metric, unit, d, se = _seed_spread(ca, cb, common)
    if se == 0:  # identical outcomes in every seed: no spread to judge against
        verdict = "cannot be judged against the run-to-run spread, which is zero here; see the paired tests below"
    else:
        verdict = "exceeds the run-to-run spread" if abs(d) > 2 * se else "does **not** exceed the run-to-run spread"
    return (f"**{a}** vs **{b}**: mean {metric} difference {d:+.4g}{unit} (A - B) over {len(common)} cells x {seeds} seeds "
            "(a cell: one failure in one task variant), "
            f"2 SE of the seed-to-seed spread = {2 * se:.3g}{unit} -> the difference {verdict}; "
            f"{paired}.")


# ---------------------------------------------------------------------------- report
def _fmt(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if abs(x) < 1e-12:  # round-off (e.g. 1.4e-17): reads as 0
        return "0"
    return f"{x:.{digits}g}" if abs(x) < 1e-3 else f"{x:.{digits}f}"




REPORT_HEADINGS: tuple[str, ...] = (
    "rank", "rank by recovery", "strategy", "failure cells", "completed after failure", "recovered after failure", "completed, no failure", "median post max err (mm)",
    "p95 post max err (mm)", "median r_i at failure", "worst r_i at failure", "worst w_i at failure",
    "median min r at failure", "joint-limit steps", "slack solves",
)


def rank_strategies(stats: dict[str, StrategyStats], endpoint: str = "completion") -> list[str]:
    """Strategies by completion rate after a failure (``endpoint="completion"``) or by
    recovery rate (``"recovery"``: within tolerance once the recovery window has passed),
    higher first, then median post-failure max position error (smaller first); missing values
    rank last."""
    if endpoint not in ("completion", "recovery"):
        raise ValueError(f"endpoint must be 'completion' or 'recovery', got {endpoint!r}")

    def rank_key(s: str) -> tuple[float, float]:
        st = stats[s]
        rate = st.completion_rate if endpoint == "completion" else st.recovery_rate
        cr = rate if math.isfinite(rate) else -1.0
        me = st.median_post_max_mm if math.isfinite(st.median_post_max_mm) else math.inf
        return (-cr, me)

    return sorted(stats, key=rank_key)


def _table_row(rank: int, st: StrategyStats, recovery_rank: int | None = None) -> list[str]:
    """One row of the per-strategy table, formatted (columns :data:`REPORT_HEADINGS`):
    ``rank`` by completion, ``recovery_rank`` by recovery (both endpoints side by side)."""
    return [
        str(rank), "-" if recovery_rank is None or not math.isfinite(st.recovery_rate) else str(recovery_rank),
        st.strategy, str(st.failure_cells),
        f"{100 * st.completion_rate:.1f}%" if math.isfinite(st.completion_rate) else "-",
        f"{100 * st.recovery_rate:.1f}%" if math.isfinite(st.recovery_rate) else "-",
        f"{100 * st.nominal_completion_rate:.0f}%" if math.isfinite(st.nominal_completion_rate) else "-",
        _fmt(st.median_post_max_mm), _fmt(st.p95_post_max_mm), _fmt(st.median_r, 4), _fmt(st.worst_r, 4),
        _fmt(st.worst_w, 4), _fmt(st.median_min_r, 4), str(st.joint_limit_steps), str(st.slack_solves),
    ]


def _header_lines(man: dict[str, Any], finished: int) -> list[str]:
    """The title and the campaign's settings."""
    args = man["arguments"]
    expected = man.get("cells")
    return [
        f"# Failure-injection campaign: {man.get('scenario_name', '')}",
        "",
        f"- scenario: `{man['scenario']}` (sha256 `{man['scenario_sha256'][:12]}...`)",
        f"- strategies: {', '.join(args['strategies'])}",
        f"- failed joints: {', '.join(args['joints'])}; {args['failures']} failure(s) per cell"
        + (" (both lock at the same time)" if args["failures"] == 2 else ""),
        f"- failure times (s): {', '.join(f'{t:.3f}' for t in args['times'])}",
        f"- seeds: {args['seeds']} (base seed {args['seed']})",
        *([f"- failure modes: {', '.join(args['modes'])}; detection delay (s): "
           + ", ".join(f"{m} {d:g}" for m, d in args["detection_delays"].items())] if "modes" in args else []),
        f"- cells: {finished} of {expected} finished" + ("" if finished == expected else " (**incomplete campaign**)"),
        "",
    ]


def _table_lines(table_rows: list[list[str]], ranking: list[str], by_recovery: list[str]) -> list[str]:
    """The per-strategy table and the ranking sentences (by completion and by recovery)."""
    return [
        "## Per strategy",
        "",
        "Rows in the order of the completion ranking, with the rank by recovery beside it. "
        "Completion and errors over the cells with a failure; 'recovered after failure': within "
        "tolerance once the recovery window has passed, over the cells where that could be judged "
        "(a run that ends inside the window with the task lost is not judged); 'completed, no failure' is the "
        "no-failure cell(s); median / worst r_i and worst w_i: over failure cells, the failed joint's "
        "relative / reduced manipulability just before it locked; median min r at failure: the "
        "worst case over all working joints at that moment (what the maximin strategies raise); "
        "joint-limit steps and slack solves: totals over all cells.",
        "",
        "| " + " | ".join(REPORT_HEADINGS) + " |",
        "|" + "|".join("---" for _ in REPORT_HEADINGS) + "|",
        *["| " + " | ".join(r) + " |" for r in table_rows],
        "",
        "## Ranking",
        "",
        "By completion rate after a failure, then median post-failure max position error: "
        + " > ".join(f"**{s}**" for s in ranking) + ".",
        "",
        "By recovery rate (the endpoint of the post-recovery tolerance curve), then the same error: "
        + " > ".join(f"**{s}**" for s in by_recovery) + ".",
        "",
        "Neighbours in the completion ranking, cell by cell (descriptive; the pre-specified tests are under "
        "'Paired comparisons'):",
        "",
    ]


_SHORT: tuple[tuple[str, str], ...] = (
    ("#", "rank by completion after a failure"), ("#rec", "rank by recovery"), ("strategy", ""), ("cells", "failure cells"), ("done", "completed after a failure"),
    ("rec", "recovered after a failure (judged cells)"),
    ("nom", "completed with no failure"), ("err50", "median post-failure max position error, mm"),
    ("err95", "its 95th percentile, mm"), ("r_f50", "median failed-joint r_i at the failure"),
    ("r_f min", "worst failed-joint r_i"), ("w_f min", "worst failed-joint w_i"),
    ("r50", "median min_i r_i at the failure"), ("limit", "joint-limit steps"), ("slack", "slack solves"),
)
"""Short printed headers (and their legend) of :data:`REPORT_HEADINGS`, in order."""


def _print_table(title: str, table_rows: list[list[str]]) -> None:
    """Print the per-strategy table in short-header column groups that fit the terminal."""
    from ftcontrol.io.console import Column, print_table

    cols = [Column(h, short, legend, fmt=str, key_column=h in ("rank", "strategy"))
            for h, (short, legend) in zip(REPORT_HEADINGS, _SHORT)]
    print_table(title, cols, [dict(zip(REPORT_HEADINGS, tr)) for tr in table_rows], note=f"full table: {REPORT_MD}")


def campaign_family(args: dict[str, Any], rows: Sequence[Row]) -> Family:
    """The pre-specified comparisons of a campaign: ``arguments.comparisons`` of
    ``campaign.json`` (``[[arm, reference], ...]``) when the campaign declares them, else
    :func:`~ftcontrol.experiments.campaign.family.design_family` of its strategies, starts
    and modes (never of the arms that happen to have rows)."""
    declared = args.get("comparisons")
    if declared:
        pairs = tuple((str(a), str(b)) for a, b in declared)
        return Family(f"declared by the campaign ({len(pairs)} comparison(s))", pairs)
    fail = [r for r in rows if r.get("failed_joints") and not r.get("error")]
    return design_family(args["strategies"], args.get("starts") or ["scenario"], args.get("modes") or ["locked"],
                         with_mode=has_free_rows(fail))


def _rate_text(k: int, n: int, rate: float | None, ci: list[float] | None) -> tuple[str, str]:
    return ("-" if rate is None else f"{k} ({100 * rate:.1f} %)",
            "-" if ci is None else f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %")


def _evaluation_lines(out: Path, rows: list[Row], man: dict[str, Any]) -> list[str]:
    """Write ``report.json`` and ``tolerance_curve.png``; the Markdown of the paired tests."""
    ev = campaign_evaluation(rows, family=campaign_family(man["arguments"], rows))
    atomic_write_text(out / REPORT_JSON, json.dumps(_finite(ev), indent=1, allow_nan=False) + "\n")
    tol = num(rows[0].get("tolerance")) if rows else math.nan
    plot = write_tolerance_plot(ev, out / TOLERANCE_CURVE_PNG, str(man.get("scenario_name", "campaign")),
                                tol if math.isfinite(tol) else None)
    lines = ["", "## Completion and recovery with 95 % intervals", "",
             "Wilson 95 % intervals over cells, which are not independent within a task variant (see the cluster-level "
             "comparisons below). Recovery: within tolerance once the recovery window has passed, over the judged cells.",
             "", "| strategy | failure cells | completed | Wilson 95 % | judged for recovery | recovered | Wilson 95 % |",
             "|---|---|---|---|---|---|---|"]
    for name, e in ev["strategies"].items():
        done, done_ci = _rate_text(e["completed"], e["failure_cells"], e["completion_rate"], e["ci95"])
        if "recovered" in e:
            rec, rec_ci = _rate_text(e["recovered"], e["recovery_cells"], e["recovery_rate"], e["recovery_ci95"])
            judged = str(e["recovery_cells"])
        else:
            rec = rec_ci = judged = "-"
        lines.append(f"| {name} | {e['failure_cells']} | {done} | {done_ci} | {judged} | {rec} | {rec_ci} |")
    lines += _certified_lines(ev)
    lines += ["", "## Paired comparisons", "",
              f"Family of pre-specified comparisons: {ev['family']['rule']}. Primary analysis: the exact (or, above 16 "
              "clusters, Monte-Carlo) sign-flip test over clusters (a cluster: one task variant and seed) of the paired "
              "completion differences, Holm-adjusted within the family, with the paired effect and its cluster-bootstrap "
              "95 % interval; secondary: the exact McNemar test on cells, Holm-adjusted the same way. Every p quoted is "
              "Holm-adjusted; raw values are labelled raw.", ""] + significance_lines(ev)
    lines += ["", "## Completion and recovery against the tolerance", "", f"![tolerance curve]({plot.name})"]
    return lines


def _certified_lines(ev: dict[str, Any]) -> list[str]:
    """The Markdown of the certified failures (arms whose rows carry ``guaranteed``)."""
    arms = {k: e for k, e in ev["strategies"].items() if e.get("certified_cells")}
    if not arms:
        return []
    lines = ["", "## Failures inside the certified ranges (ft-limits)", "",
             "| arm | failure cells | guaranteed | of them recovered | of them completed |", "|---|---|---|---|---|"]
    for name, e in arms.items():
        lines.append(f"| {name} | {e['certified_cells']} | {e['guaranteed']} | {e['guaranteed_recovered']} | "
                     f"{e['guaranteed_completed']} |")
    return lines


def _arms(rows: Sequence[Row], strategies: Sequence[str]) -> tuple[dict[str, list[Row]], list[str]]:
    """Rows by arm (:func:`arm_label`; a no-failure row joins every arm of its strategy and
    start), and the arms in the order of ``strategies``."""
    with_mode = has_free_rows(rows)
    by: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        if r["failed_joints"] or not with_mode:
            by[arm_label(r, with_mode=with_mode)].append(r)
    for r in rows:
        if with_mode and not r["failed_joints"]:
            base = arm_label(r)
            for a in [a for a in by if a.rsplit("/", 1)[0] == base]:
                by[a].append(r)
    order = {s: i for i, s in enumerate(strategies)}
    arms = sorted(by, key=lambda a: (order.get(by[a][0]["strategy"], len(order)), a))
    return by, arms


def _finite(x: Any) -> Any:
    """``x`` with every NaN or infinity replaced by None (valid JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def _diverged_lines(diverged: Sequence[Row]) -> list[str]:
    """The line counting the diverged cells (none: no line)."""
    if not diverged:
        return []
    return [f"- **{len(diverged)} cell(s) diverged** (MuJoCo found the physics unstable and the run ended there): "
            "they are left out of every count, rate and test below and listed under 'Cells that diverged'.", ""]


def write_report(out_dir: str | Path, *, show: bool = False) -> Path:
    """(Re)write ``report.md`` and ``heatmap_<strategy>.png`` from ``results.csv`` and
    ``campaign.json`` in ``out_dir``; print the per-strategy table if ``show``.

    Returns:
        ``report.md``'s path.
    """
    out = Path(out_dir)
    man = read_manifest(out)
    args = man["arguments"]
    every = sorted(read_results(out / RESULTS_CSV), key=lambda r: r["cell_id"])
    diverged = [r for r in every if is_diverged(r)]
    rows = [r for r in every if not is_diverged(r)]  # a diverged run is no outcome: left out of every figure
    by, strategies = _arms(rows, args["strategies"])
    stats = {s: strategy_stats(s, by[s]) for s in strategies}
    ranking = rank_strategies(stats)
    by_recovery = rank_strategies(stats, "recovery")
    rec_rank = {s: i for i, s in enumerate(by_recovery, 1)}
    table_rows = [_table_row(i, stats[s], rec_rank[s]) for i, s in enumerate(ranking, 1)]
    joints_order = list(man.get("joints_of_arm", args["joints"]))
    scale = shared_scale([heatmap_grid(by[s], joints_order, args["times"], e)[2] for s in strategies
                          for e in ("completion", "recovery")], rows)
    heat = [write_heatmap(out / heatmap_name(s), s, by[s], joints_order, args["times"], scale)
            for s in strategies]
    lines = _header_lines(man, len(every)) + _diverged_lines(diverged) + _table_lines(table_rows, ranking, by_recovery)
    lines += ["- " + _compare_pair(a, b, by, int(args["seeds"])) for a, b in zip(ranking, ranking[1:])]
    lines += _evaluation_lines(out, every, man)
    errs = [r for r in rows if r.get("error")]
    if errs:
        lines += ["", "## Cells that raised", ""] + [f"- `{r['cell_id']}`: {r['error']}" for r in errs]
    if diverged:
        lines += ["", "## Cells that diverged", ""] + [f"- `{r['cell_id']}`: {r['error']}" for r in diverged]
    lines += ["", "## Heat maps", ""] + [f"![{p.stem}]({p.name})" for p in heat]
    report = atomic_write_text(out / REPORT_MD, "\n".join(lines) + "\n")
    if show:
        _print_table(f"campaign {man.get('scenario_name', '')}: {len(every)} cells"
                     + (f", {len(diverged)} diverged (left out)" if diverged else ""), table_rows)
        print(f"wrote {report} and {len(heat)} heat map(s) in {out}")
        print("ranked by completion after a failure; by recovery: " + " > ".join(by_recovery))
    return report
