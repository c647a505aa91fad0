"""Campaign heat maps: one PNG per strategy, failed joint(s) x failure time, coloured by the
post-failure max position error (mm, mean over seeds; ``*`` marks cells where the task was
not completed) on one logarithmic colour scale shared by every strategy of the campaign,
with the tolerance marked on the colour bar. Figures are built with :class:`matplotlib.figure.Figure` (no pyplot
state, no backend switch)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ftcontrol.experiments.campaign.store import flag, num
from ftcontrol.io.atomic import atomic_path

__all__ = ["HeatScale", "cell_coordinates", "heatmap_grid", "shared_scale", "write_heatmap"]

Row = dict[str, str]


def cell_coordinates(r: Row) -> tuple[str, str]:
    """(failed joints, failure time with 3 decimals) of a failure row."""
    return (r["failed_joints"], f"{float(r['failure_time']):.3f}")


def heatmap_grid(
    rows: Sequence[Row], joints_order: Sequence[str], times: Sequence[float]
) -> tuple[list[str], list[str], NDArray[np.float64], dict[tuple[str, str], list[bool]]]:
    """The failure sets (rows, in joint order), the time keys (columns), the matrix of
    mean post-failure max errors (mm, NaN where no finite value) and each cell's
    ``task_completed`` flags."""
    order = list(joints_order)
    fr = [r for r in rows if r["failed_joints"]]
    sets = sorted({r["failed_joints"] for r in fr}, key=lambda s: [order.index(j) if j in order else 99 for j in s.split("+")])
    tkeys = [f"{t:.3f}" for t in times]
    vals: dict[tuple[str, str], list[float]] = defaultdict(list)
    done: dict[tuple[str, str], list[bool]] = defaultdict(list)
    for r in fr:
        vals[cell_coordinates(r)].append(num(r["post_max_position"]) * 1e3)
        done[cell_coordinates(r)].append(flag(r["task_completed"]))
    M = np.full((len(sets), len(tkeys)), np.nan)
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            v = [x for x in vals.get((s, t), []) if math.isfinite(x)]
            if v:
                M[i, j] = float(np.mean(v))
    return sets, tkeys, M, done


class HeatScale(NamedTuple):
    """The colour scale shared by every heat map of one campaign: logarithmic in the
    post-failure max position error (mm) from ``vmin`` to ``vmax``, the tolerance marked
    on the colour bar."""

    vmin: float
    vmax: float
    tolerance_mm: float | None


def shared_scale(grids: Sequence[NDArray[np.float64]], rows: Sequence[Row]) -> HeatScale:
    """One :class:`HeatScale` for ``grids`` (the :func:`heatmap_grid` matrices of every
    strategy): their finite positive range (widened to a decade at least, and to include
    the tolerance read from the rows' ``tolerance`` column, m)."""
    vals = np.concatenate([g[np.isfinite(g) & (g > 0)] for g in grids]) if grids else np.empty(0)
    tols = [num(r.get("tolerance", "")) * 1e3 for r in rows]
    tol = next((t for t in tols if math.isfinite(t) and t > 0), None)
    lo = float(vals.min()) if vals.size else (tol or 1.0) / 10
    hi = float(vals.max()) if vals.size else (tol or 1.0) * 10
    if tol is not None:
        lo, hi = min(lo, tol / 3), max(hi, tol * 3)
    if hi / lo < 10:
        mid = math.sqrt(hi * lo)
        lo, hi = mid / math.sqrt(10), mid * math.sqrt(10)
    return HeatScale(lo, hi, tol)


def write_heatmap(path: Path, strategy: str, rows: Sequence[Row], joints_order: Sequence[str], times: Sequence[float],
                  scale: HeatScale | None = None) -> Path:
    """Write the heat map of one strategy's rows to ``path`` (PNG, atomically).

    ``scale``: the campaign's shared colour scale (:func:`shared_scale`; default: this
    strategy's own range). Cells are annotated with their value (mm, 3 significant
    digits; ``*``: task not completed); values below ``scale.vmin`` are drawn in its colour.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    sets, tkeys, M, done = heatmap_grid(rows, joints_order, times)
    sc = scale or shared_scale([M], rows)
    width = max(5.2, 1.6 + 0.9 * max(len(tkeys), 2))
    fig = Figure(figsize=(width, 1.9 + 0.42 * max(len(sets), 2)), layout="constrained")
    ax = fig.add_subplot()
    norm = LogNorm(vmin=sc.vmin, vmax=sc.vmax, clip=True)
    im = ax.imshow(np.where(M > 0, M, sc.vmin), aspect="auto", cmap="viridis", origin="upper", norm=norm)
    cb = fig.colorbar(im, ax=ax, shrink=0.95)
    cb.set_label("post-failure max\nposition error (mm, log)", fontsize=8)
    if sc.tolerance_mm is not None:
        cb.ax.axhline(sc.tolerance_mm, color="red", lw=2)
        cb.ax.text(1.05, sc.tolerance_mm, " tol", color="red", fontsize=7, va="center", transform=cb.ax.get_yaxis_transform())
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            if np.isfinite(M[i, j]):
                ok = all(done.get((s, t), [False]))
                frac = norm(max(M[i, j], sc.vmin))
                ax.text(j, i, f"{M[i, j]:.3g}" + ("" if ok else "*"), ha="center", va="center", fontsize=7,
                        color="white" if frac < 0.6 else "black")
    ax.set_xticks(range(len(tkeys)), [f"{t:.2f}" for t in times], fontsize=8)
    ax.set_yticks(range(len(sets)), sets, fontsize=8)
    ax.set_xlabel("failure time (s)")
    ax.set_ylabel("failed joint(s)")
    ax.set_title(f"{strategy}: post-failure max position error (mm)\n"
                 "* task not completed; mean over seeds; one colour scale for all strategies", fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
