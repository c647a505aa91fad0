"""The Rerun blueprint (view layout) of a run recording, its 3D camera, the time-series
plots, and the timeline they use.

* :func:`eye_controls`: the 3D view's camera of a :class:`~ftcontrol.io.camera.Framing`.
* :func:`make_blueprint`: the layout a recording opens on (its 3D view draws the
  end-effector trace's pieces up to the time cursor: :mod:`ftcontrol.io.rerun_trace`).
* :data:`PLOTS`: the time-series plots, each also showing the failure marks of
  ``marks/<plot>`` (vertical lines the recording sends at each failure and delayed detection).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import rerun.blueprint as rrb

from ftcontrol.io.camera import Framing
from ftcontrol.io.recording_schema import TIMELINE
from ftcontrol.io.rerun_trace import TRACE_ENTITY

__all__ = ["PLOTS", "TIMELINE", "eye_controls", "make_blueprint", "trace_time_range"]

PLOTS: dict[str, tuple[str, ...]] = {
    "r": ("/measures/r",),
    "w": ("/measures/w", "/measures/min_r"),
    "tracking": ("/tracking/position_error", "/tracking/orientation_error"),
    "slack": ("/controller/slack",),
    "q": ("/joints/q",),
}
"""Each time-series plot of the blueprint: the entities it shows (marks: ``marks/<plot>``)."""


def _series_view(plot: str, name: str, contents: Iterable[str], origin: str = "/") -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=origin, contents=[*(f"{c}/**" for c in contents), f"/marks/{plot}/**"], name=name,
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True),
    )


def make_blueprint(*, has_orientation: bool = True, framing: Framing | None = None,
                   extra_views: Sequence[rrb.View] = ()) -> rrb.Blueprint:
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
        framing: the 3D view's initial camera (:func:`~ftcontrol.io.camera.frame_points`); ``None``: Rerun's
            default (the whole scene, floor included).
        extra_views: more views (the risk map's: :mod:`ftcontrol.io.rerun_risk`), in tabs
            under the 3D view.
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
    arm = rrb.Spatial3DView(origin="/world", name="arm", eye_controls=eye_controls(framing),
                            overrides={f"/{TRACE_ENTITY}": trace_time_range(TIMELINE)})
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(arm, rrb.Tabs(*extra_views), row_shares=[3, 2]) if extra_views else arm,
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


def trace_time_range(timeline: str) -> rrb.VisibleTimeRanges:
    """The 3D view's visible time range of :data:`~ftcontrol.io.rerun_trace.TRACE_ENTITY`:
    from the start of ``timeline`` to the time cursor."""
    return rrb.VisibleTimeRanges([rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(),
                                                       end=rrb.TimeRangeBoundary.cursor_relative())])
