"""The Rerun blueprint (view layout) of a run recording, its 3D camera, the failure marks on
the time-series plots, and the timeline they use.

* :func:`frame_points`: an orbit camera (:class:`Framing`) that frames a cloud of points
  (the arm's bodies over the run and the target path), for any arm and any path, through
  the cloud's :class:`ViewSphere` (which tells whether a camera still frames a grown cloud).
* :func:`make_blueprint`: the layout a recording opens on (its 3D view draws the
  end-effector trace's pieces up to the time cursor: :mod:`ftcontrol.io.rerun_trace`).
* :func:`send_failure_marks`: a vertical line on every time-series plot at each failure's
  time (legend ``<joint> locked``) and, when detection is delayed, at its detection
  (``<joint> detected``); entities ``marks/<plot>/<joint>_locked`` / ``_detected``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from ftcontrol.io.rerun_columns import TimeIndex, many_scalars, sender, static_batches, static_logger
from ftcontrol.io.rerun_trace import TRACE_ENTITY, trace_time_range

__all__ = ["MARK_ENTITY_PATHS", "PLOTS", "TIMELINE", "Framing", "ViewSphere", "eye_controls", "frame_points", "frame_sphere",
           "make_blueprint", "send_failure_marks", "spatial3d_view", "view_sphere"]

TIMELINE = "sim_time"
"""Name of the (duration) timeline holding simulated time in seconds."""

FOV_Y = math.radians(55.0)
"""Vertical field of view of the viewer's 3D camera (Rerun's default)."""

PLOTS: dict[str, tuple[str, ...]] = {
    "r": ("/measures/r",),
    "w": ("/measures/w", "/measures/min_r"),
    "tracking": ("/tracking/position_error", "/tracking/orientation_error"),
    "slack": ("/controller/slack",),
    "q": ("/joints/q",),
}
"""Each time-series plot of the blueprint: the entities it shows (marks: ``marks/<plot>``)."""

MARK_ENTITY_PATHS: dict[str, str] = {
    "marks/<plot>/<joint>_locked": (
        "SeriesLines over sim_time: a vertical line (two values at the failure time spanning the plot's data) "
        "on each time-series plot (r, w, tracking, slack, q) at each failure"
    ),
    "marks/<plot>/<joint>_detected": "the same at the failure's detection, when it is later than the failure",
}
"""The entities written by :func:`send_failure_marks`."""

_LOCK_COLOR = (230, 20, 20)
_DETECT_COLOR = (255, 150, 40)


class Framing(NamedTuple):
    """An orbit camera of the 3D view (world frame, metres)."""

    position: tuple[float, float, float]
    look_target: tuple[float, float, float]
    eye_up: tuple[float, float, float] = (0.0, 0.0, 1.0)


class ViewSphere(NamedTuple):
    """The sphere a camera of :func:`frame_points` is framed on: the bounding-box centre
    ``center`` (m) of the points, the largest distance ``radius`` (m) of a point from it, and
    whether the cloud is ``flat`` (seen from higher up)."""

    center: tuple[float, float, float]
    radius: float
    flat: bool

    def still_frames(self, other: ViewSphere, *, grow: float = 1.15, shrink: float = 0.8) -> bool:
        """Whether the camera framed on this sphere also frames ``other``'s points: ``other``
        lies inside this sphere grown by ``grow`` (``|c' - c| + R' <= grow R``; below the
        camera's ``margin`` of 1.25, so every point of ``other`` stays in view), it is not much
        smaller (``R' >= shrink R``: the arm does not shrink on screen) and seen from the same
        elevation (``flat``)."""
        gap = float(np.linalg.norm(np.subtract(other.center, self.center)))
        return other.flat == self.flat and gap + other.radius <= grow * self.radius and other.radius >= shrink * self.radius


def view_sphere(points: NDArray[np.float64], *, min_radius: float = 0.1) -> ViewSphere | None:
    """The :class:`ViewSphere` of ``points`` (``(N, 3)``, non-finite rows ignored; radius at
    least ``min_radius``), or ``None`` if none is finite."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] == 0:
        return None
    lo, hi = p.min(axis=0), p.max(axis=0)
    c = 0.5 * (lo + hi)
    R = max(float(np.max(np.linalg.norm(p - c, axis=1))), min_radius)
    ext = hi - lo
    flat = bool(ext[2] < 0.2 * max(ext[0], ext[1], 1e-9))
    return ViewSphere((float(c[0]), float(c[1]), float(c[2])), R, flat)


def frame_sphere(sphere: ViewSphere | None, *, margin: float = 1.25) -> Framing | None:
    """The orbit camera on ``sphere``: it looks at the centre ``c`` from the front right
    (azimuth -55 deg from +x, elevation 25 deg; 60 deg for a flat cloud such as a planar arm)
    at the distance ``D = margin R / sin(FOV_Y / 2)`` at which the sphere grown by ``margin``
    fills the vertical field of view."""
    if sphere is None:
        return None
    el = math.radians(60.0 if sphere.flat else 25.0)
    az = math.radians(-55.0)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    D = margin * sphere.radius / math.sin(FOV_Y / 2)
    pos = np.asarray(sphere.center) + D * d
    return Framing((float(pos[0]), float(pos[1]), float(pos[2])), sphere.center)


def frame_points(points: NDArray[np.float64], *, margin: float = 1.25, min_radius: float = 0.1) -> Framing | None:
    """A camera that sees every point (``(N, 3)``, non-finite rows ignored), or ``None``:
    :func:`frame_sphere` of their :func:`view_sphere` (the bounding-box centre ``c``, the
    radius ``R = max |p - c|``, at least ``min_radius``)."""
    return frame_sphere(view_sphere(points, min_radius=min_radius), margin=margin)


def _series_view(plot: str, name: str, contents: Iterable[str], origin: str = "/") -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=origin, contents=[*(f"{c}/**" for c in contents), f"/marks/{plot}/**"], name=name,
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True),
    )


def make_blueprint(*, has_orientation: bool = True, framing: Framing | None = None) -> rrb.Blueprint:
    """The layout a recording opens on: the 3D view of ``world`` beside the plots (the view
    shows the end-effector trace's pieces from the run's start to the time cursor, a visible
    time range on :data:`~ftcontrol.io.rerun_trace.TRACE_ENTITY`; everything else at the cursor).

    Right column, top to bottom: ``r_i`` per joint, ``w`` and ``min r``, the tracking errors
    (the slack flag and the event log in tabs beside it), the joint angles (the per-joint
    plots are tall enough for a legend of every joint and the marks); every plot also
    shows the failure marks (``marks/<plot>``). The time panel (collapsed to its controls)
    is on the ``sim_time`` timeline.

    Args:
        has_orientation: include ``tracking/orientation_error`` in the tracking view.
        framing: the 3D view's initial camera (:func:`frame_points`); ``None``: Rerun's
            default (the whole scene, floor included).
    """
    tracking_contents = ["/tracking/position_error"]
    if has_orientation:
        tracking_contents.append("/tracking/orientation_error")
    plots = rrb.Vertical(
        _series_view("r", "relative manipulability r_i (dimensionless)", PLOTS["r"]),
        _series_view("w", "w and min r (dimensionless)", PLOTS["w"]),
        rrb.Tabs(
            _series_view("tracking", "tracking error (m, rad)", tracking_contents),
            _series_view("slack", "QP slack (1 = task relaxed)", PLOTS["slack"]),
            rrb.TextLogView(origin="/events", name="events"),
        ),
        _series_view("q", "joint angles q (rad)", PLOTS["q"]),
        row_shares=[4, 2.4, 2.4, 4],
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="arm", eye_controls=eye_controls(framing),
                              overrides={f"/{TRACE_ENTITY}": trace_time_range(TIMELINE)}),
            plots,
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=False,
    )


def eye_controls(framing: Framing | None) -> rrb.EyeControls3D | None:
    """The 3D view's camera of ``framing`` (None: Rerun's default)."""
    if framing is None:
        return None
    return rrb.EyeControls3D(position=framing.position, look_target=framing.look_target, eye_up=framing.eye_up)


def spatial3d_view(item: object) -> rrb.Spatial3DView | None:
    """The (first) 3D view of a blueprint or container."""
    if isinstance(item, rrb.Spatial3DView):
        return item
    for child in getattr(getattr(item, "root_container", item), "contents", None) or ():
        found = spatial3d_view(child)
        if found is not None:
            return found
    return None


def _span(values: Sequence[NDArray[np.float64]]) -> tuple[float, float]:
    """(min, max) of the finite entries (0, 1 if none; widened if flat)."""
    fin = [v[np.isfinite(v)] for v in (np.asarray(x, dtype=np.float64).ravel() for x in values)]
    allv = np.concatenate(fin) if fin else np.empty(0)
    if allv.size == 0:
        return 0.0, 1.0
    lo, hi = float(allv.min()), float(allv.max())
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5 * max(abs(lo), 1.0), hi + 0.5 * max(abs(hi), 1.0)
    lo = min(lo, 0.0) if lo >= 0 else lo
    return lo, hi + 0.05 * (hi - lo)  # the mark's top shows above the highest curve


def send_failure_marks(
    rec: rr.RecordingStream,
    failures: Sequence[tuple[str, float, float]],
    spans: Mapping[str, Sequence[NDArray[np.float64]]],
    *,
    style: Callable[[str, Hashable, Callable[[], Any]], None] | None = None,
) -> None:
    """Vertical failure marks on every plot of :data:`PLOTS`.

    Args:
        rec: the recording.
        failures: ``(joint, failure time, detection time)`` (s) of each failure.
        spans: for each plot key, the arrays it shows (the mark spans their finite range;
            ``r`` and ``slack`` always span ``[0, 1]``).
        style: ``style(entity, key, make)`` sends the style archetype ``make()`` of an
            entity (built once per ``key``); None: each is logged statically here.
    """
    send, log = sender(rec), static_logger(rec)
    if style is None:
        def style(entity: str, key: Hashable, make: Callable[[], Any]) -> None:
            log(entity, static_batches(key, make))

    sends: list[tuple[str, float, tuple[float, float]]] = []  # (entity, time, (lo, hi))
    for plot in PLOTS:
        lo, hi = (0.0, 1.0) if plot in ("r", "slack") else _span(spans.get(plot, ()))
        for joint, t_fail, t_det in failures:
            marks = [("locked", float(t_fail), _LOCK_COLOR)]
            if t_det > t_fail + 1e-9:
                marks.append(("detected", float(t_det), _DETECT_COLOR))
            for what, tm, color in marks:
                entity = f"marks/{plot}/{joint}_{what}"
                name = f"{joint} {what}"
                style(entity, ("mark", name, color), lambda: rr.SeriesLines(
                    names=name, colors=[color], widths=1.5, aggregation_policy="minmax"))
                sends.append((entity, tm, (lo, hi)))
    index: dict[float, TimeIndex] = {}  # one per failure or detection time, shared by the plots
    for (entity, tm, _), values in zip(sends, many_scalars([np.asarray(v) for _, _, v in sends])):
        if tm not in index:
            index[tm] = TimeIndex(TIMELINE, [tm, tm])
        send(entity, index[tm], values)
