"""Campaign heat maps: one PNG per strategy, failed joint(s) x failure time, coloured by the
post-failure max position error (mm, mean over seeds; ``*`` marks cells where the task was
not completed). Figures are built with :class:`matplotlib.figure.Figure` (no pyplot
state, no backend switch)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ftcontrol.experiments.campaign.store import flag, num
from ftcontrol.io.atomic import atomic_path

__all__ = ["cell_coordinates", "heatmap_grid", "write_heatmap"]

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


def write_heatmap(path: Path, strategy: str, rows: Sequence[Row], joints_order: Sequence[str], times: Sequence[float]) -> Path:
    """Write the heat map of one strategy's rows to ``path`` (PNG, atomically)."""
    from matplotlib.figure import Figure

    sets, tkeys, M, done = heatmap_grid(rows, joints_order, times)
    fig = Figure(figsize=(1.2 + 1.3 * max(len(tkeys), 2), 1.2 + 0.55 * max(len(sets), 2)))
    ax = fig.add_subplot()
    im = ax.imshow(M, aspect="auto", cmap="viridis", origin="upper")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label("post-failure max position error (mm)")
    finite = M[np.isfinite(M)]
    mid = float(np.nanmean(finite)) if finite.size else 0.0
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            if np.isfinite(M[i, j]):
                ok = all(done.get((s, t), [False]))
                ax.text(j, i, f"{M[i, j]:.3g}" + ("" if ok else "*"), ha="center", va="center", fontsize=8,
                        color="white" if M[i, j] < mid else "black")
    ax.set_xticks(range(len(tkeys)), [f"{t:.2f}" for t in times])
    ax.set_yticks(range(len(sets)), sets)
    ax.set_xlabel("failure time (s)")
    ax.set_ylabel("failed joint(s)")
    ax.set_title(f"{strategy}: post-failure max position error (mm)\n(* = task not completed; mean over seeds)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
