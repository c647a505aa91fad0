"""What ``ftcontrol compare`` shows: the terminal table and the PNG plots.

The table (:func:`print_compare_table`) uses short headers with a legend and splits its
columns into groups that fit the terminal (100 columns when not a terminal); the files
(``summary.csv``, ``summary.md``) keep the full values. The plots (:func:`write_plots`) draw
one line per strategy, each with its own colour, line style and marker so strategies whose
curves coincide stay distinguishable, and mark each failure at its time (solid) and, when
detection is delayed, at its detection (dotted).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ftcontrol.io.filenames import COMPARE_CSV, COMPARE_MD, MIN_R_PNG, TRACKING_ERROR_PNG, W_PNG
from ftcontrol.io.atomic import atomic_path
from ftcontrol.io.console import Column, fmt_number, print_table

__all__ = ["COMPARE_COLUMNS", "FailureMark", "print_compare_table", "write_plots"]


def _mrad(v: Any) -> str:
    return fmt_number(None if v is None else float(v) * 1e3)


COMPARE_COLUMNS: tuple[Column, ...] = (
    Column("strategy", "strategy", key_column=True, fmt=str),
    Column("task_completed", "done", "task completed (error within tolerance all run)"),
    Column("pre_rms_position_mm", "pre rms", "position error before the failure (whole run if none), rms, mm"),
    Column("pre_max_position_mm", "pre max", "same, max, mm"),
    Column("post_rms_position_mm", "post rms", "position error after the failure, rms, mm"),
    Column("post_max_position_mm", "post max", "same, max, mm"),
    Column("max_orientation_rad", "ori max", "max orientation error, mrad", fmt=_mrad),
    Column("min_r_pre_failure", "r pre", "min_i r_i before the failure"),
    Column("min_r_at_failure", "r fail", "min_i r_i at the failure"),
    Column("failed_joint_r_at_failure", "r_f", "failed joint's r_i at the failure"),
    Column("failed_joint_w_at_failure", "w_f", "failed joint's w_i at the failure"),
    Column("final_min_r", "r end", "final min_i r_i"),
    Column("final_w", "w end", "final w"),
    Column("slack_solves", "slack", "QP solves that needed the task slack"),
    Column("joint_limit_steps", "limit", "steps with a joint at a limit"),
    Column("realtime_factor", "xRT", "simulated / wall-clock time"),
)
"""The printed columns (keys: the csv columns of ``ftcontrol.experiments.compare.COLUMNS``)."""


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
          panels: list[tuple[str, str, float]], title: str) -> Path:
    """One PNG: ``panels`` = [(series key, y label with unit, scale)], one line per strategy."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 1.2 + 3.0 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    colours = [f"C{i % 10}" for i in range(len(series))]
    for ax, (key, ylabel, scale) in zip(axes[:, 0], panels):
        for i, (strat, s) in enumerate(series.items()):
            n = len(s["t"])
            ax.plot(s["t"], s[key] * scale, label=strat, color=colours[i], ls=_STYLES[i % len(_STYLES)],
                    lw=2.2 - 0.15 * (i % 5), marker=_MARKERS[i % len(_MARKERS)], ms=4,
                    markevery=(max(n // 12, 1) * i // max(len(series), 1), max(n // 12, 1)) if n else None)
        for f in failures:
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
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("simulated time t (s)")
    axes[0, 0].set_title(title, fontsize=10)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside right upper", fontsize=8, title="strategy",
               title_fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path


def write_plots(out_dir: Path, series: dict[str, dict[str, np.ndarray]], failures: Sequence[FailureMark], name: str,
                has_orientation: bool) -> list[Path]:
    """Write ``min_r.png``, ``w.png`` and ``tracking_error.png`` into ``out_dir``.

    ``series[strategy]`` holds the arrays ``t`` (s), ``min_r``, ``w``, ``pos_err`` (m) and
    ``ori_err`` (rad) of one run.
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
    paths.append(_plot(out_dir / TRACKING_ERROR_PNG, series, failures, panels, f"{name}: tracking error"))
    return paths
