"""Fig. 3 and Fig. 4 of Roberts & Maciejewski (IEEE T-RA 12(4), 1996): the planar 3R arm.

The arm has three unit links (1 m) and the task is the end-effector position ``(x, y)``,
so ``m = 2``, ``n = 3`` and there is one degree of redundancy. The measures do not depend
on ``t1`` (a rotation of the whole arm rotates the task rows), so they are plotted over
``(t2, t3)`` in ``[-pi, pi]^2`` (radians).

With one degree of redundancy the null vector built from minors (paper eq. 22),

    n = [sin t3,  -sin t3 - sin(t2 + t3),  sin t2 + sin(t2 + t3)],

satisfies ``J n = 0`` and, for unit links, ``||n|| = w(J)`` (Yoshikawa manipulability, in
m^2/rad^2 for links of 1 m) and ``|n_i| = w_i``, the reduced manipulability after locking
joint ``i``. Hence, in closed form on the whole grid,

* Fig. 3: ``min_i w_i = min_i |n_i|``;
* Fig. 4: ``min_i r_i = min_i |n_i| / ||n||`` (relative manipulability, dimensionless).

Fig. 4 attains its global maximum ``1/sqrt(3) = 0.57735`` exactly on the non-singular
configurations with ``t2 + t3 = k pi`` (the "optimal lines", drawn bold), where
``|n_1| = |n_2| = |n_3|``. It is zero where one component of ``n`` vanishes (Theorem 1):
``t3 = k pi`` (joint 1), ``t2 = +-pi`` or ``t2 + 2 t3 = 2 k pi`` (joint 2), and
``t3 = +-pi`` or ``2 t2 + t3 = 2 k pi`` (joint 3).

Singular configurations: ``J`` loses rank where all links are collinear,
``t2, t3 in {0, +-pi}`` (9 grid points). There ``n = 0``, ``w = 0`` and the full-task
measures of the paper are undefined; the grid stores ``min_w = min_r = 0`` (the limit along
the zero lines through these points, and the value of the full-rank formulas), whereas
:func:`ftcontrol.core.measures.fault_tolerance` would report the *constrained* measures of the
paper's Section V. A point counts as singular with the same rule as
:func:`ftcontrol.core.measures.fault_tolerance`: ``sigma_2 <= DEFAULT_RTOL * sigma_1``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.measures import DEFAULT_RTOL
from ftcontrol.io.atomic import atomic_path
from ftcontrol.io.filenames import FIG3_PNG, FIG4_PNG, PLANAR_GRID_CSV

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "Planar3RGrid",
    "planar3r_grid",
    "planar3r_jacobian",
    "planar3r_null_vector",
    "write_figures",
    "FIG3_NAME",
    "FIG4_NAME",
    "CSV_NAME",
    "MAX_RESOLUTION",
    "MIN_RESOLUTION",
]

FloatArray = NDArray[np.float64]

FIG3_NAME, FIG4_NAME, CSV_NAME = FIG3_PNG, FIG4_PNG, PLANAR_GRID_CSV  # names: ftcontrol.io.filenames
MIN_RESOLUTION = 3
"""Fewest grid points per axis of :func:`write_figures` (-pi, 0, pi)."""
MAX_RESOLUTION = 1001
"""Most grid points per axis of :func:`write_figures`: 1001 x 1001 points (a 52 MB CSV, about
350 MB of memory and 25 s here; 361 takes 13 s)."""


class Planar3RGrid(NamedTuple):
    """Worst-case fault-tolerance measures of the planar 3R arm on a ``(t2, t3)`` grid.

    Attributes:
        t2: ``(R,)`` joint-2 angles in radians, ``linspace(-pi, pi, R)``.
        t3: ``(R,)`` joint-3 angles in radians, ``linspace(-pi, pi, R)``.
        min_w: ``(R, R)``, ``min_w[i, j] = min_k w_k`` at ``(t2[i], t3[j])`` (Fig. 3),
            in m^2/rad^2 (links of 1 m).
        min_r: ``(R, R)``, ``min_r[i, j] = min_k r_k`` at ``(t2[i], t3[j])`` (Fig. 4),
            dimensionless in ``[0, 1/sqrt(3)]``.
    """

    t2: FloatArray
    t3: FloatArray
    min_w: FloatArray
    min_r: FloatArray


def planar3r_jacobian(t1: float, t2: float, t3: float) -> FloatArray:
    """Analytic ``2 x 3`` Jacobian of the unit-link planar 3R arm, task ``(x, y)``.

    ``x = c1 + c12 + c123``, ``y = s1 + s12 + s123``; column ``i`` is ``d(x, y)/d t_i``
    (metres per radian)."""
    a = np.cumsum([t1, t2, t3])
    s, c = np.sin(a), np.cos(a)
    return np.array([[-s.sum(), -s[1:].sum(), -s[2]], [c.sum(), c[1:].sum(), c[2]]])


def planar3r_null_vector(t2: FloatArray | float, t3: FloatArray | float) -> FloatArray:
    """Paper eq. (22), ``n = [sin t3, -sin t3 - sin(t2+t3), sin t2 + sin(t2+t3)]``,
    broadcast over ``t2``, ``t3``; the leading axis of the result has length 3."""
    t2a, t3a = np.asarray(t2, dtype=np.float64), np.asarray(t3, dtype=np.float64)
    s23 = np.sin(t2a + t3a)
    return np.stack(np.broadcast_arrays(np.sin(t3a), -np.sin(t3a) - s23, np.sin(t2a) + s23))


def planar3r_grid(resolution: int = 361) -> Planar3RGrid:
    """Evaluate ``min_i w_i`` and ``min_i r_i`` of the planar 3R arm on a square grid.

    Closed form for one degree of redundancy (see the module docstring):
    ``w = ||n||``, ``w_i = |n_i|``, ``r_i = |n_i| / ||n||`` with ``n`` from eq. (22).
    Singular grid points (``sigma_2 <= DEFAULT_RTOL * sigma_1``) hold 0 in both arrays.

    Args:
        resolution: number of samples per axis over ``[-pi, pi]`` (>= 2). The default 361
            gives a step of 1 degree and contains ``0``, ``+-pi/2`` and ``+-pi`` exactly.

    Returns:
        A :class:`Planar3RGrid` with ``"ij"`` indexing (first axis ``t2``).
    """
    if int(resolution) != resolution or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution!r}")
    t = np.linspace(-math.pi, math.pi, int(resolution))
    T2, T3 = np.meshgrid(t, t, indexing="ij")
    nv = planar3r_null_vector(T2, T3)  # (3, R, R)
    an = np.abs(nv)
    w = np.sqrt((nv * nv).sum(axis=0))
    # sigma_1^2 from G = J J^T: tr G = ||J||_F^2 = |j1|^2 + |j2|^2 + |j3|^2, det G = w^2
    trG = (3.0 + 2 * np.cos(T2) + 2 * np.cos(T3) + 2 * np.cos(T2 + T3)) + (2.0 + 2 * np.cos(T3)) + 1.0
    sig1_sq = 0.5 * (trG + np.sqrt(np.maximum(trG * trG - 4.0 * w * w, 0.0)))
    regular = w > DEFAULT_RTOL * sig1_sq  # sigma_2 / sigma_1 = w / sigma_1^2
    min_w = np.where(regular, an.min(axis=0), 0.0)
    min_r = np.divide(an.min(axis=0), w, out=np.zeros_like(w), where=regular)
    return Planar3RGrid(t, t.copy(), min_w, min_r)


def _pi_ticks(ax: Axes) -> None:
    """Ticks at multiples of pi/2 on both axes, labelled in radians."""
    ticks = [-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi]
    labels = [r"$-\pi$", r"$-\pi/2$", r"$0$", r"$\pi/2$", r"$\pi$"]
    ax.set_xticks(ticks, labels)
    ax.set_yticks(ticks, labels)


def _optimal_lines(ax: Axes) -> None:
    """Bold lines ``t2 + t3 = k pi`` (k = -1, 0, 1) inside ``[-pi, pi]^2``."""
    for k in (-1, 0, 1):
        lo, hi = max(-math.pi, k * math.pi - math.pi), min(math.pi, k * math.pi + math.pi)
        x = np.array([lo, hi])
        label = r"optimal: $\theta_2+\theta_3=k\pi$" if k == 0 else None
        ax.plot(x, k * math.pi - x, color="black", linewidth=3.0, label=label)


def _contour_figure(grid: Planar3RGrid, Z: FloatArray, title: str, cbar_label: str, levels: Sequence[float], path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 6.0), dpi=120)
    ax = fig.add_subplot()
    X, Y = np.meshgrid(grid.t2, grid.t3, indexing="ij")
    cf = ax.contourf(X, Y, Z, levels=list(levels), cmap="viridis", extend="neither")
    cs = ax.contour(X, Y, Z, levels=list(levels)[1:-1], colors="white", linewidths=0.5, alpha=0.7)
    ax.clabel(cs, list(cs.levels)[::4], inline=True, fontsize=7, fmt="%.2f")
    _optimal_lines(ax)
    ax.set_xlim(-math.pi, math.pi)
    ax.set_ylim(-math.pi, math.pi)
    ax.set_aspect("equal")
    _pi_ticks(ax)
    ax.set_xlabel(r"$\theta_2$ (rad)")
    ax.set_ylabel(r"$\theta_3$ (rad)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    cb = fig.colorbar(cf, ax=ax, shrink=0.85)
    cb.set_label(cbar_label)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    return path


def write_figures(out_dir: Path, resolution: int = 361) -> list[Path]:
    """Write Fig. 3, Fig. 4 (PNG, built on a :class:`matplotlib.figure.Figure`) and the grid as a long-format CSV.

    Files (``out_dir`` is created if needed):

    * ``fig3_min_reduced_manipulability.png``: contours of ``min_i w_i`` over
      ``(t2, t3)`` in radians;
    * ``fig4_min_relative_manipulability.png``: contours of ``min_i r_i``;
    * ``planar3r_grid.csv``: header ``t2,t3,min_w,min_r`` and ``resolution**2`` rows
      (``t2`` varies slowest), angles in radians.

    Returns:
        The three paths in that order.
    """
    if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        raise ValueError(f"resolution must be in {MIN_RESOLUTION}..{MAX_RESOLUTION}, got {resolution!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    grid = planar3r_grid(resolution)
    ref = "Roberts & Maciejewski (1996)"
    sub = r"planar 3R, unit links, task $(x, y)$, independent of $\theta_1$"
    wmax = max(float(np.ceil(grid.min_w.max() * 10) / 10), 0.1)  # a coarse grid may hold only singular points
    fig3 = _contour_figure(
        grid,
        grid.min_w,
        f"Fig. 3 of {ref}: worst-case reduced manipulability\n" + r"$\min_i w_i$, " + sub,
        r"$\min_i w_i$",
        np.linspace(0.0, wmax, 21).tolist(),
        out / FIG3_NAME,
    )
    fig4 = _contour_figure(
        grid,
        grid.min_r,
        f"Fig. 4 of {ref}: worst-case relative manipulability\n" + r"$\min_i r_i$ (max $1/\sqrt{3}=0.577$), " + sub,
        r"$\min_i r_i$",
        np.linspace(0.0, 0.6, 25).tolist(),
        out / FIG4_NAME,
    )
    T2, T3 = np.meshgrid(grid.t2, grid.t3, indexing="ij")
    table = np.column_stack([T2.ravel(), T3.ravel(), grid.min_w.ravel(), grid.min_r.ravel()])
    csv = out / CSV_NAME
    with atomic_path(csv) as tmp:
        np.savetxt(tmp, table, delimiter=",", header="t2,t3,min_w,min_r", comments="", fmt="%.10g")
    return [fig3, fig4, csv]
