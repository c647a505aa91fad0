"""The risk map (:mod:`ftcontrol.experiments.risk`) in a run's recording, logged through
:class:`~ftcontrol.io.recording.RunRecording`'s public interface (its stream ``rec`` and
``add_views``); the entities ``risk/*`` are in :data:`~ftcontrol.io.recording_schema.ENTITY_PATHS`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import ArrayLike

from ftcontrol.io.recording import RunRecording
from ftcontrol.io.recording_schema import TIMELINE

__all__ = ["log_risk_map"]


def log_risk_map(recording: RunRecording, joint_names: Sequence[str], times: ArrayLike, survives: ArrayLike,
                 duration: float, *, png: bytes | None = None) -> None:
    """Log a risk map (``survives``: ``(J, K)`` bool, joints x failure instants ``times`` in s)
    on ``recording`` after its rows, before its close, and show it in tabs under the 3D view:
    a time-series view (a lock of joint ``a`` at ``t_k``: a point at row ``a + 1``, red square
    fatal, green dot survivable) and ``png`` (``risk_map.png``) as an image."""
    ok, t, J = np.asarray(survives, dtype=bool), np.asarray(times, dtype=np.float64), len(joint_names)
    if ok.shape != (J, t.size):
        raise ValueError(f"survives has shape {ok.shape}, expected ({J}, {t.size}) (joints x instants)")
    rows = np.broadcast_to(np.arange(1.0, J + 1.0)[:, None], ok.shape)
    marks = rr.components.MarkerShape
    for what, mask, color, marker, size in (("fatal", ~ok, (200, 20, 25), marks.Square, 6.0),
                                            ("survivable", ok, (120, 190, 120), marks.Circle, 2.5)):
        recording.rec.log(f"risk/{what}", rr.SeriesPoints(names=[f"{j} {what}" for j in joint_names], colors=[color] * J,
                                                          markers=[marker] * J, marker_sizes=[size] * J), static=True)
        cols = rr.Scalars.columns(scalars=np.where(mask, rows, np.nan).T.reshape(-1)).partition([J] * t.size)
        recording.rec.send_columns(f"risk/{what}", indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=cols)
    span = rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                         end=rrb.TimeRangeBoundary.absolute(seconds=float(duration)))
    views: list[rrb.View] = [rrb.TimeSeriesView(
        origin="/", contents=["/risk/fatal/**", "/risk/survivable/**"], axis_x=rrb.TimeAxis(view_range=span),
        name=f"risk map: a lock at t of the joint of row 1..{J} ({', '.join(joint_names)}): red fatal, green survivable",
        axis_y=rrb.ScalarAxis(range=(0.5, J + 0.5), zoom_lock=True), plot_legend=rrb.PlotLegend(visible=False))]
    if png is not None:
        recording.rec.log("risk/map", rr.EncodedImage(contents=png, media_type="image/png"), static=True)
        views.append(rrb.Spatial2DView(origin="/risk/map", name="risk map (image)"))
    recording.add_views(*views)
