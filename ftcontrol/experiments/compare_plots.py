"""What ``ftcontrol compare`` shows: the terminal table and the PNG plots.

The table's columns are :data:`TABLE`: summary paths of the schema
(:mod:`ftcontrol.io.summary_schema`) with their headings, completion and recovery side by
side; it gives the files' columns (``summary.csv``, ``summary.md``, full values) and the
printed table (:func:`print_compare_table`: short headers with a legend, split into column
groups that fit the terminal, 100 columns when not a terminal). The plots
(:func:`write_plots`) draw one line per strategy, each with its own colour, line style and
marker so strategies whose curves coincide stay distinguishable, and mark each failure at
its time (solid) and, when detection is delayed, at its detection (dotted); the tracking
error plot also draws the tolerances, shades the recovery windows and says in the legend
whether each strategy completed and recovered the task.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ftcontrol.io.atomic import atomic_path
from ftcontrol.io.console import Column, fmt_number, print_table
from ftcontrol.io.filenames import COMPARE_CSV, COMPARE_MD, MIN_R_PNG, TRACKING_ERROR_PNG, W_PNG
from ftcontrol.io.summary_schema import field_unit, flat_name, value_at

__all__ = ["COMPARE_COLUMNS", "TABLE", "FailureMark", "TableColumn", "print_compare_table", "write_plots"]


class TableColumn(NamedTuple):
    """One column of the comparison table, read from the run summary's schema.

    Attributes:
        paths: the summary paths (:func:`~ftcontrol.io.summary_schema.field_info`) it shows;
            several: their largest value (``max_orientation``: before and after the failure).
        label: the human heading, without its unit (the unit is the schema's, scaled).
        short: the printed header; ``legend``: what it means.
        scale: display factor (``1e3``: m -> mm, rad -> mrad in the printed table).
        csv_scale: whether the files carry the scaled value too (the ``_mm`` columns).
    """

    paths: tuple[str, ...]
    label: str
    short: str
    legend: str = ""
    scale: float = 1.0
    csv_scale: bool = True

    @property
    def unit(self) -> str | None:
        """The unit shown (the schema's, with ``scale``: m -> mm, rad -> mrad)."""
        u = field_unit(self.paths[0])
        if u in (None, "1"):
            return None
        return {("m", 1e3): "mm", ("rad", 1e3): "mrad"}.get((u, self.scale), u) if self.csv_scale else u

    @property
    def name(self) -> str:
        """The csv column: the flat name of the (last) path, ``max_<x>`` over several, with
        ``_<unit>`` for scaled values and maxima (``pre_rms_position_mm``, ``max_orientation_rad``)."""
        base = flat_name(self.paths[0]) if len(self.paths) == 1 else self.paths[0].rsplit(".", 1)[1]
        return f"{base}_{self.unit}" if (self.scale != 1.0 and self.csv_scale) or len(self.paths) > 1 else base

    @property
    def heading(self) -> str:
        """The Markdown heading: the label with its unit."""
        return self.label + (f" ({self.unit})" if self.unit else "")

    def value(self, summary: dict[str, Any]) -> Any:
        """This column's value in a run summary (None where the summary has none)."""
        vals = [value_at(summary, p) for p in self.paths]
        if len(vals) > 1:
            present = [v for v in vals if v is not None]
            return max(present) if present else None
        v = vals[0]
        if isinstance(v, float) and self.csv_scale and self.scale != 1.0:
            return v * self.scale
        return v


TABLE: tuple[TableColumn, ...] = (
    TableColumn(("strategy",), "strategy", "strategy"),
    TableColumn(("task_completed",), "task completed", "done", "task completed (error within tolerance all run)"),
    TableColumn(("task_recovered",), "task recovered", "rec",
                "task recovered (within tolerance once the recovery window has passed; - not judged or no failure)"),
    TableColumn(("tracking.pre_failure.rms_position",), "pre rms pos", "pre rms",
                "position error before the failure (whole run if none), rms, mm", 1e3),
    TableColumn(("tracking.pre_failure.max_position",), "pre max pos", "pre max", "same, max, mm", 1e3),
    TableColumn(("tracking.post_failure.rms_position",), "post rms pos", "post rms",
                "position error after the failure, rms, mm", 1e3),
    TableColumn(("tracking.post_failure.max_position",), "post max pos", "post max", "same, max, mm", 1e3),
    TableColumn(("tracking.post_recovery.max_position",), "post-recovery max pos", "rec max",
                "position error once the recovery window has passed, max, mm", 1e3),
    TableColumn(("tracking.pre_failure.max_orientation", "tracking.post_failure.max_orientation"), "max ori", "ori max",
                "max orientation error, mrad", 1e3, csv_scale=False),
    TableColumn(("min_r_pre_failure",), "min r pre", "r pre", "min_i r_i before the failure"),
    TableColumn(("min_r_at_failure",), "min r at failure", "r fail", "min_i r_i at the failure"),
    TableColumn(("failed_joint_r_at_failure",), "r_i at failure", "r_f", "failed joint's r_i at the failure"),
    TableColumn(("failed_joint_w_at_failure",), "w_i at failure", "w_f", "failed joint's w_i at the failure"),
    TableColumn(("final_min_r",), "final min r", "r end", "final min_i r_i"),
    TableColumn(("final_w",), "final w", "w end", "final w"),
    TableColumn(("slack_solves",), "slack solves", "slack", "QP solves that needed the task slack"),
    TableColumn(("joint_limit_steps",), "limit steps", "limit", "steps with a joint at a limit"),
    TableColumn(("realtime_factor",), "x real time", "xRT", "simulated / wall-clock time"),
)
"""The comparison table (``summary.csv``, ``summary.md``, the printed table), in order:
completion and recovery side by side."""


def _fmt(c: TableColumn) -> Callable[[Any], str]:
    if c.paths == ("strategy",):
        return str
    if c.scale != 1.0 and not c.csv_scale:  # a value kept in SI units in the files, scaled for reading
        return lambda v: fmt_number(None if v is None else float(v) * c.scale)
    return fmt_number


COMPARE_COLUMNS: tuple[Column, ...] = tuple(
    Column(c.name, c.short, c.legend, fmt=_fmt(c), key_column=c.paths == ("strategy",)) for c in TABLE
)
"""The printed columns (derived from :data:`TABLE`)."""


def print_compare_table(rows: Sequence[dict[str, Any]], title: str) -> None:
    """Print the comparison table (see :data:`COMPARE_COLUMNS`)."""
    print_table(title, COMPARE_COLUMNS, rows, note=f"full values: {COMPARE_CSV} / {COMPARE_MD}")


class FailureMark(NamedTuple):
    """A failure drawn on a plot: joint name, failure time and detection time (s)."""

    joint: str
    time: float
    detected: float


_STYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


def _plot(path: Path, series: dict[str, dict[str, np.ndarray]], failures: Sequence[FailureMark],
          panels: list[tuple[str, str, float]], title: str, labels: dict[str, str] | None = None,
          tolerances: dict[str, float] | None = None, window: float | None = None) -> Path:
    """One PNG: ``panels`` = [(series key, y label with unit, scale)], one line per strategy
    (legend text ``labels[strategy]``, default the name); ``tolerances[key]`` (in the series'
    unit) drawn as a horizontal line; ``window`` (s): each failure's recovery window shaded
    (from its detection on)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 1.2 + 3.0 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    colours = [f"C{i % 10}" for i in range(len(series))]
    for ax, (key, ylabel, scale) in zip(axes[:, 0], panels):
        for i, (strat, s) in enumerate(series.items()):
            n = len(s["t"])
            ax.plot(s["t"], s[key] * scale, label=(labels or {}).get(strat, strat), color=colours[i], ls=_STYLES[i % len(_STYLES)],
                    lw=2.2 - 0.15 * (i % 5), marker=_MARKERS[i % len(_MARKERS)], ms=4,
                    markevery=(max(n // 12, 1) * i // max(len(series), 1), max(n // 12, 1)) if n else None)
        for f in failures:
            if window:
                ax.axvspan(f.detected, f.detected + window, color="0.5", alpha=0.15, lw=0)
            ax.axvline(f.time, color="k", ls="-", lw=1.0, alpha=0.7)
            ax.annotate(f"{f.joint} locks", xy=(f.time, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                        textcoords="offset points", fontsize=8)
            if f.detected > f.time:
                ax.axvline(f.detected, color="k", ls=":", lw=1.0, alpha=0.7)
                ax.annotate("detected", xy=(f.detected, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -24),
                            textcoords="offset points", fontsize=7)
        if key.endswith("_err"):  # errors span decades (one diverging strategy flattens the rest): log axis
            vals = np.concatenate([np.asarray(s[key], dtype=float) * scale for s in series.values()])
            pos = vals[np.isfinite(vals) & (vals > 0)]
            if pos.size and pos.max() / max(np.percentile(pos, 5), 1e-12) > 100:
                ax.set_yscale("log")
                ax.set_ylim(bottom=max(np.percentile(pos, 5) / 3, 1e-4))
                ylabel += ", log scale"
        if tolerances and key in tolerances:
            _tolerance_line(ax, tolerances[key] * scale, ylabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("simulated time t (s)")
    axes[0, 0].set_title(title, fontsize=10)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside right upper", fontsize=8, title="strategy",
               title_fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path


def _tolerance_line(ax: Any, tol: float, ylabel: str) -> None:
    """The tolerance as a dashed red line; on a linear axis whose data stay far below it, a
    note instead (the line would flatten the curves)."""
    lo, hi = ax.get_ylim()
    unit = ylabel.split("(", 1)[1].split(")", 1)[0] if "(" in ylabel else ""
    if ax.get_yscale() == "linear" and tol > 2 * hi:
        ax.annotate(f"tolerance {tol:g} {unit}: above this range", xy=(0.0, 1.0), xycoords="axes fraction",
                    xytext=(3, -10), textcoords="offset points", fontsize=7, color="red")
        return
    if tol >= hi:  # the line and its label inside the axes, not over the title
        ax.set_ylim(lo, tol * (2.0 if ax.get_yscale() == "log" else 1.15))
    ax.axhline(tol, color="red", ls="--", lw=1.0, alpha=0.8)
    ax.annotate("tolerance", xy=(0.0, tol), xycoords=("axes fraction", "data"), xytext=(3, 2),
                textcoords="offset points", fontsize=7, color="red")


def _outcome(done: bool | None, recovered: bool | None) -> str:
    def yn(v: bool | None) -> str:
        return "-" if v is None else ("yes" if v else "no")

    return f"completed {yn(done)}, recovered {yn(recovered)}"


def write_plots(out_dir: Path, series: dict[str, dict[str, np.ndarray]], failures: Sequence[FailureMark], name: str,
                has_orientation: bool, summaries: dict[str, dict[str, Any]] | None = None) -> list[Path]:
    """Write ``min_r.png``, ``w.png`` and ``tracking_error.png`` into ``out_dir``.

    ``series[strategy]`` holds the arrays ``t`` (s), ``min_r``, ``w``, ``pos_err`` (m) and
    ``ori_err`` (rad) of one run. With the runs' ``summaries``, the tracking-error plot shows
    both endpoints side by side: each strategy's legend entry says whether it completed the
    task and whether it recovered, the tolerances are drawn, and the recovery windows (from
    each detection, ``recovery_window`` s, after which recovery is judged) are shaded.
    """
    paths = [
        _plot(out_dir / MIN_R_PNG, series, failures, [("min_r", "min_i r_i (dimensionless)", 1.0)],
              f"{name}: worst-case relative manipulability min_i r_i"),
        _plot(out_dir / W_PNG, series, failures, [("w", "w = sqrt(det(J J^T)) (scaled task, dimensionless)", 1.0)],
              f"{name}: manipulability w of the working joints"),
    ]
    panels = [("pos_err", "position error (mm)", 1e3)]
    if has_orientation:
        panels.append(("ori_err", "orientation error (mrad)", 1e3))
    labels = tolerances = window = None
    if summaries:
        labels = {s: f"{s}\n({_outcome(sm.get('task_completed'), sm.get('task_recovered'))})" for s, sm in summaries.items()}
        first = next(iter(summaries.values()))
        tolerances = {"pos_err": float(first["tolerance"]), "ori_err": float(first["orientation_tolerance"])}
        window = float(first["recovery_window"]) if failures else None
    title = f"{name}: tracking error" + ("; shaded: recovery window after each detection" if window else "")
    paths.append(_plot(out_dir / TRACKING_ERROR_PNG, series, failures, panels, title, labels, tolerances, window))
    return paths
