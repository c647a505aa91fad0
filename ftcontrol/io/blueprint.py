"""The Rerun blueprint (view layout) of a run recording and the timeline it uses."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

__all__ = ["TIMELINE", "make_blueprint", "time_column"]

TIMELINE = "sim_time"
"""Name of the (duration) timeline holding simulated time in seconds."""


def time_column(times: NDArray[np.float64]) -> rr.TimeColumn:
    """The :data:`TIMELINE` index column of ``times`` (s) for ``send_columns``."""
    return rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=np.float64))


def make_blueprint(*, has_orientation: bool = True) -> rrb.Blueprint:
    """The layout a recording opens on: the 3D view of ``world`` beside the plots.

    Right column, top to bottom: ``r_i`` per joint, ``w`` and ``min r``, the tracking errors
    (and the slack flag in a tab), the joint angles, and the event log. The time panel is on
    the ``sim_time`` timeline.

    Args:
        has_orientation: include ``tracking/orientation_error`` in the tracking view.
    """
    tracking_contents = ["/tracking/position_error"]
    if has_orientation:
        tracking_contents.append("/tracking/orientation_error")
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="/measures/r", name="relative manipulability r_i"),
        rrb.TimeSeriesView(origin="/measures", contents=["/measures/w", "/measures/min_r"], name="w and min r"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin="/tracking", contents=tracking_contents, name="tracking error"),
            rrb.TimeSeriesView(origin="/controller", name="QP slack (infeasible)"),
        ),
        rrb.TimeSeriesView(origin="/joints/q", name="joint angles q (rad)"),
        rrb.TextLogView(origin="/events", name="events"),
        row_shares=[2, 2, 2, 2, 1.5],
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="arm"),
            plots,
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )
