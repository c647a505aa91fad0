"""``ftcontrol compare``: one scenario under several redundancy-resolution strategies.

For each strategy the scenario is run once (same start, path and failures); the output
folder (default ``runs/compare-<scenario name>``) receives::

    summary.csv, summary.md          one row per strategy (see COLUMNS)
    <strategy>/run.rrd               Rerun recording (unless --no-log), all with the
                                     application id "ftcontrol" and the recording name
                                     "<scenario> [<strategy>]", so ``rerun */run.rrd``
                                     opens them side by side
    <strategy>/summary.json          the run summary (ftcontrol.io.summary)
    min_r.png, w.png, tracking_error.png
                                     one line per strategy over simulated time, failure
                                     times marked by labelled dashed vertical lines

Strategies the arm cannot use (``pairwise-maximin`` with one degree of redundancy) are
skipped with a note when the strategy list is ``all``, and are an :class:`InputError`
when named explicitly.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.control import STRATEGIES
from ftcontrol.errors import InputError, ScenarioError
from ftcontrol.io.summary import csv_value
from ftcontrol.sim.scenario import Scenario, load_scenario

__all__ = [
    "COLUMNS",
    "compare_strategies",
    "parse_strategies",
    "resolve_strategies",
    "run_compare",
    "summary_row",
]

COLUMNS: tuple[tuple[str, str], ...] = (
    ("strategy", "strategy"),
    ("task_completed", "task completed"),
    ("pre_rms_position_mm", "pre rms pos (mm)"),
    ("pre_max_position_mm", "pre max pos (mm)"),
    ("post_rms_position_mm", "post rms pos (mm)"),
    ("post_max_position_mm", "post max pos (mm)"),
    ("max_orientation_rad", "max ori (rad)"),
    ("min_r_pre_failure", "min r pre"),
    ("min_r_at_failure", "min r at failure"),
    ("failed_joint_r_at_failure", "r_i at failure"),
    ("failed_joint_w_at_failure", "w_i at failure"),
    ("final_min_r", "final min r"),
    ("final_w", "final w"),
    ("slack_solves", "slack solves"),
    ("joint_limit_steps", "limit steps"),
    ("realtime_factor", "x real time"),
)
"""(csv column, human heading) of the comparison table, in order."""


# ---------------------------------------------------------------------------- strategies
def parse_strategies(text: str | None, *, field: str = "--strategies") -> list[str] | None:
    """Parse ``--strategies``: ``None``/``"all"`` gives ``None`` (all, skipping the ones
    the arm cannot use), else the comma list (validated against :data:`STRATEGIES`).

    Raises:
        InputError: an unknown or repeated name, or an empty list.
    """
    if text is None or text.strip().lower() == "all":
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise InputError(f"empty strategy list; valid: {', '.join(STRATEGIES)}", field=field)
    for s in names:
        if s not in STRATEGIES:
            raise InputError(f"unknown strategy {s!r}; valid: {', '.join(STRATEGIES)}", field=field)
    if len(set(names)) != len(names):
        raise InputError(f"a strategy is listed twice: {','.join(names)}", field=field)
    return names


def resolve_strategies(
    sc: Scenario, strategies: Sequence[str] | None, *, field: str = "--strategies", quiet: bool = False
) -> list[str]:
    """The strategies to run on ``sc``: each is checked by building the simulation.

    ``strategies=None`` means all of :data:`STRATEGIES`; those the arm cannot use are
    skipped with a printed note. A strategy named explicitly that the arm cannot use is an
    :class:`InputError`. Other scenario errors propagate unchanged.
    """
    from ftcontrol.sim.simulation import build_simulation

    explicit = strategies is not None
    names = list(STRATEGIES) if strategies is None else list(strategies)
    for s in names:
        if s not in STRATEGIES:
            raise InputError(f"unknown strategy {s!r}; valid: {', '.join(STRATEGIES)}", field=field)
    ok: list[str] = []
    for s in names:
        try:
            build_simulation(sc, strategy=s)
        except ScenarioError as exc:
            if exc.field != "[controller].strategy":
                raise
            if explicit:
                raise InputError(f"strategy {s!r} cannot be used on this arm: {exc.detail}", source=sc.source, field=field) from None
            if not quiet:
                print(f"note: skipping {s}: {exc.detail}")
            continue
        ok.append(s)
    if not ok:
        raise InputError("no strategy left to run", field=field)
    return ok


# ---------------------------------------------------------------------------- rows
def _mm(x: Any) -> float | None:
    return None if x is None else float(x) * 1e3


def summary_row(summary: dict[str, Any]) -> dict[str, Any]:
    """One comparison-table row (keys: the csv columns of :data:`COLUMNS`) from a run summary."""
    pre = summary["tracking"]["pre_failure"]
    post = summary["tracking"]["post_failure"]
    oris = [v for v in (pre.get("max_orientation"), post.get("max_orientation")) if v is not None]
    return {
        "strategy": summary["strategy"],
        "task_completed": bool(summary["task_completed"]),
        "pre_rms_position_mm": _mm(pre["rms_position"]),
        "pre_max_position_mm": _mm(pre["max_position"]),
        "post_rms_position_mm": _mm(post["rms_position"]),
        "post_max_position_mm": _mm(post["max_position"]),
        "max_orientation_rad": max(oris) if oris else None,
        "min_r_pre_failure": summary["min_r_pre_failure"],
        "min_r_at_failure": summary.get("min_r_at_failure"),
        "failed_joint_r_at_failure": summary["failed_joint_r_at_failure"],
        "failed_joint_w_at_failure": summary["failed_joint_w_at_failure"],
        "final_min_r": summary["final_min_r"],
        "final_w": summary["final_w"],
        "slack_solves": int(summary["slack_solves"]),
        "joint_limit_steps": int(summary["joint_limit_steps"]),
        "realtime_factor": summary["realtime_factor"],
    }


def _cell(v: Any) -> str:
    """Human formatting of one table value."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.3e}"
    return str(v)


def _write_tables(out_dir: Path, rows: list[dict[str, Any]], title: str) -> tuple[Path, Path]:
    keys = [k for k, _ in COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for r in rows:
        w.writerow([csv_value(r[k]) for k in keys])
    csv_path = out_dir / "summary.csv"
    csv_path.write_text(buf.getvalue(), encoding="utf-8")
    heads = [h for _, h in COLUMNS]
    lines = [f"# {title}", "", "| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_cell(r[k]) for k in keys) + " |")
    md_path = out_dir / "summary.md"
    md_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return csv_path, md_path


def _print_table(rows: list[dict[str, Any]], title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title)
    for k, h in COLUMNS:
        t.add_column(h, justify="left" if k == "strategy" else "right")
    for r in rows:
        t.add_row(*[_cell(r[k]) for k, _ in COLUMNS])
    con = Console()
    if not con.is_terminal:
        con = Console(width=220)
    con.print(t)


# ---------------------------------------------------------------------------- plots
def _plot(
    path: Path,
    series: dict[str, dict[str, np.ndarray]],
    failures: list[tuple[str, float]],
    panels: list[tuple[str, str, float]],
    title: str,
) -> Path:
    """One PNG: ``panels`` = [(series key, y label, scale)], one line per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 3.6 * len(panels)), sharex=True, squeeze=False)
    for ax, (key, ylabel, scale) in zip(axes[:, 0], panels):
        for strat, s in series.items():
            ax.plot(s["t"], s[key] * scale, label=strat, lw=1.3)
        for joint, tf in failures:
            ax.axvline(tf, color="k", ls="--", lw=1.0)
            ax.annotate(f"{joint} locks", xy=(tf, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                        textcoords="offset points", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("simulated time t (s)")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _write_plots(out_dir: Path, series: dict[str, dict[str, np.ndarray]], failures: list[tuple[str, float]], name: str,
                 has_orientation: bool) -> list[Path]:
    paths = [
        _plot(out_dir / "min_r.png", series, failures, [("min_r", "min_i r_i (-)", 1.0)],
              f"{name}: worst-case relative manipulability min_i r_i"),
        _plot(out_dir / "w.png", series, failures, [("w", "w = sqrt(det(J J^T)) (-, scaled task)", 1.0)],
              f"{name}: manipulability w of the working joints"),
    ]
    panels = [("pos_err", "position error (mm)", 1e3)]
    if has_orientation:
        panels.append(("ori_err", "orientation error (mrad)", 1e3))
    paths.append(_plot(out_dir / "tracking_error.png", series, failures, panels, f"{name}: tracking error"))
    return paths


# ---------------------------------------------------------------------------- running
def _run_one(payload: tuple[dict[str, Any], str, str, str | None, bool, str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one strategy (picklable entry point for worker processes)."""
    from ftcontrol.experiments.runner import run_scenario

    data, source, strategy, out, log, recording_name = payload
    sc = Scenario.model_validate({**data, "source": source})
    res = run_scenario(sc, strategy=strategy, out_dir=None if out is None else Path(out), log=log,
                       recording_name=recording_name)
    rec = res.record
    k = rec.size
    series = {
        "t": np.asarray(rec.t[:k]), "min_r": np.asarray(rec.min_r[:k]), "w": np.asarray(rec.w[:k]),
        "pos_err": np.asarray(rec.pos_err[:k]), "ori_err": np.asarray(rec.ori_err[:k]),
    }
    return res.summary, series


def compare_strategies(
    scenario: Scenario,
    strategies: Sequence[str] | None,
    out_dir: Path,
    log: bool = True,
    workers: int = 1,
    *,
    show: bool = True,
) -> list[dict[str, Any]]:
    """Run ``scenario`` under each strategy and write the comparison into ``out_dir``.

    Args:
        scenario: the scenario (its own ``[controller].strategy`` is overridden).
        strategies: names to run, or ``None`` for all (skipping the ones the arm cannot
            use, with a printed note). An explicitly named strategy the arm cannot use
            raises :class:`InputError`.
        out_dir: output folder (created).
        log: write ``<strategy>/run.rrd`` recordings.
        workers: parallel worker processes (``spawn`` context); 1 runs in this process.
        show: print the progress bar, the table and the ``rerun`` command.

    Returns:
        The table rows (see :data:`COLUMNS`), in the order of ``strategies``.

    Raises:
        InputError: bad strategy names / scenario; nothing is written in that case.
    """
    if workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    names = resolve_strategies(scenario, strategies, quiet=not show)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = scenario.model_dump()
    payloads = {
        s: (data, scenario.source, s, str(out_dir / s), log, f"{scenario.display_name} [{s}]") for s in names
    }
    results: dict[str, tuple[dict[str, Any], dict[str, np.ndarray]]] = {}
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]compare"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                  TimeElapsedColumn(), transient=True, disable=not show) as bar:
        tid = bar.add_task("", total=len(names))
        if workers == 1 or len(names) == 1:
            for s in names:
                bar.update(tid, description=s)
                results[s] = _run_one(payloads[s])
                bar.advance(tid)
        else:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(workers, len(names)), mp_context=ctx) as pool:
                futs = {pool.submit(_run_one, payloads[s]): s for s in names}
                for fut in as_completed(futs):
                    results[futs[fut]] = fut.result()
                    bar.update(tid, description=futs[fut])
                    bar.advance(tid)

    rows = [summary_row(results[s][0]) for s in names]
    title = f"{scenario.display_name}: strategy comparison"
    _write_tables(out_dir, rows, title)
    first = results[names[0]][0]
    failures = [(f["joint"], float(f["time"])) for f in first["failures"]]
    has_ori = any(np.any(np.isfinite(results[s][1]["ori_err"])) for s in names)
    _write_plots(out_dir, {s: results[s][1] for s in names}, failures, scenario.display_name, has_ori)
    if show:
        _print_table(rows, title)
        print(f"wrote {out_dir / 'summary.csv'}, {out_dir / 'summary.md'}, min_r.png, w.png, tracking_error.png, "
              f"and <strategy>/summary.json in {out_dir}")
        if log:
            print("open all recordings together: rerun " + " ".join(str(out_dir / s / "run.rrd") for s in names))
    return rows


def run_compare(args: argparse.Namespace) -> int:
    """``ftcontrol compare`` (see :func:`compare_strategies`); returns the exit code."""
    sc = load_scenario(args.scenario)
    strategies = parse_strategies(args.strategies)
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", field="--workers")
    out = Path(args.out) if args.out else Path("runs") / f"compare-{sc.display_name}"
    compare_strategies(sc, strategies, out, log=not args.no_log, workers=args.workers)
    return 0
