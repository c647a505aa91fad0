"""Campaign heat maps: one PNG per arm, completion and recovery side by side. Each panel is
failed joint(s) x failure time: the left one coloured by the post-failure max position
error (mm, mean over the cell's runs, i.e. seeds and task variants; ``*`` marks cells where
the task was not completed in some run), the right
one by the post-recovery max position error (the errors once the recovery window has
passed; ``*``: not recovered, ``n/j``: not judged, the run ended inside the window with the
task lost), both on one logarithmic colour scale shared by every arm of the campaign, with
the tolerance marked on the colour bar. Figures are built with
:class:`matplotlib.figure.Figure` (no pyplot state, no backend switch)."""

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

__all__ = ["ENDPOINTS", "HeatScale", "cell_coordinates", "has_recovery", "heatmap_grid", "shared_scale", "write_heatmap"]

Row = dict[str, str]


def cell_coordinates(r: Row) -> tuple[str, str]:
    """(failed joints, failure time with 3 decimals) of a failure row."""
    return (r["failed_joints"], f"{float(r['failure_time']):.3f}")


ENDPOINTS: dict[str, tuple[str, str]] = {
    "completion": ("post_max_position", "task_completed"),
    "recovery": ("post_recovery_max_position", "task_recovered"),
}
"""Per endpoint: the ``results.csv`` error column coloured and the outcome column starred."""


def _figure(r: Row, endpoint: str) -> float:
    """A row's error (mm) for ``endpoint``; for recovery, the post-failure max where the
    recovery window covered the rest of the run (then recovered iff completed)."""
    column = ENDPOINTS[endpoint][0]
    e = num(r.get(column, ""))
    if endpoint == "recovery" and not math.isfinite(e):
        e = num(r.get("post_max_position", ""))
    return e * 1e3


def heatmap_grid(
    rows: Sequence[Row], joints_order: Sequence[str], times: Sequence[float], endpoint: str = "completion"
) -> tuple[list[str], list[str], NDArray[np.float64], dict[tuple[str, str], list[bool | None]]]:
    """The failure sets (rows, in joint order), the time keys (columns), the matrix of mean
    max errors of ``endpoint`` (mm, NaN where no finite value: post-failure for
    ``"completion"``, post-recovery for ``"recovery"``) and each cell's outcomes
    (``task_completed``, or ``task_recovered`` with None where not judged)."""
    order = list(joints_order)
    fr = [r for r in rows if r["failed_joints"]]
    sets = sorted({r["failed_joints"] for r in fr}, key=lambda s: [order.index(j) if j in order else 99 for j in s.split("+")])
    tkeys = [f"{t:.3f}" for t in times]
    outcome = ENDPOINTS[endpoint][1]
    vals: dict[tuple[str, str], list[float]] = defaultdict(list)
    done: dict[tuple[str, str], list[bool | None]] = defaultdict(list)
    for r in fr:
        vals[cell_coordinates(r)].append(_figure(r, endpoint))
        o = r.get(outcome, "")
        done[cell_coordinates(r)].append(flag(o) if o in ("true", "false") else None)
    M = np.full((len(sets), len(tkeys)), np.nan)
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            v = [x for x in vals.get((s, t), []) if math.isfinite(x)]
            if v:
                M[i, j] = float(np.mean(v))
    return sets, tkeys, M, done


def has_recovery(rows: Sequence[Row]) -> bool:
    """Whether the rows carry the recovery endpoint (``task_recovered`` judged somewhere)."""
    return any(r.get("task_recovered") in ("true", "false") for r in rows if r.get("failed_joints"))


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
    """Write the heat map of one arm's rows to ``path`` (PNG, atomically): completion (left)
    and, where the rows carry it, recovery (right), side by side on one colour scale.

    ``scale``: the campaign's shared colour scale (:func:`shared_scale`; default: this
    arm's own range). Cells are annotated with their value (mm, 3 significant digits;
    ``*``: not completed / not recovered in some seed; ``n/j``: recovery not judged);
    values below ``scale.vmin`` are drawn in its colour.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    endpoints = ["completion", "recovery"] if has_recovery(rows) else ["completion"]
    grids = {e: heatmap_grid(rows, joints_order, times, e) for e in endpoints}
    sc = scale or shared_scale([g[2] for g in grids.values()], rows)
    sets, tkeys = grids["completion"][0], grids["completion"][1]
    panel_w = max(3.4, 1.2 + 0.75 * max(len(tkeys), 2))
    fig = Figure(figsize=(panel_w * len(endpoints) + 1.3, 2.1 + 0.42 * max(len(sets), 2)), layout="constrained")
    axes = fig.subplots(1, len(endpoints), squeeze=False, sharey=True)[0]
    norm = LogNorm(vmin=sc.vmin, vmax=sc.vmax, clip=True)
    titles = {"completion": "completion: post-failure max error\n* not completed",
              "recovery": "recovery: post-recovery max error\n* not recovered, n/j not judged"}
    im = None
    for ax, e in zip(axes, endpoints):
        _, _, M, done = grids[e]
        im = ax.imshow(np.where(M > 0, M, sc.vmin), aspect="auto", cmap="viridis", origin="upper", norm=norm)
        for i, s in enumerate(sets):
            for j, t in enumerate(tkeys):
                outs = done.get((s, t), [])
                if e == "recovery" and outs and all(o is None for o in outs):
                    ax.text(j, i, "n/j", ha="center", va="center", fontsize=7, color="0.3")
                    continue
                if np.isfinite(M[i, j]):
                    ok = all(o is not False for o in outs) and bool(outs)
                    frac = norm(max(M[i, j], sc.vmin))
                    ax.text(j, i, f"{M[i, j]:.3g}" + ("" if ok else "*"), ha="center", va="center", fontsize=7,
                            color="white" if frac < 0.6 else "black")
        ax.set_xticks(range(len(tkeys)), [f"{t:.2f}" for t in times], fontsize=8)
        ax.set_yticks(range(len(sets)), sets, fontsize=8)
        ax.set_xlabel("failure time (s)")
        ax.set_title(titles[e], fontsize=8)
    axes[0].set_ylabel("failed joint(s)")
    assert im is not None
    cb = fig.colorbar(im, ax=list(axes), shrink=0.95)
    label = "max position error (mm, log)"
    if sc.tolerance_mm is not None:
        cb.ax.axhline(sc.tolerance_mm, color="red", lw=2)
        label += f"\nred line: tolerance {sc.tolerance_mm:g} mm"
    cb.set_label(label, fontsize=8)
    fig.suptitle(f"{strategy}: mean over the cell's runs (seeds, task variants); * if any run failed; "
                 "one colour scale for all arms", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
