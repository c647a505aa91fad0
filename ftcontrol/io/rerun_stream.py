"""Stream a run to a Rerun recording while it is simulated, in chunks of simulated time.

:class:`RecordingStreamer` owns one :class:`rerun.RecordingStream` whose sinks are the
``.rrd`` file and, optionally, a live viewer (:func:`ftcontrol.io.rerun_live.open_live`).
At the start it sends everything static (recording name and properties, blueprint, the
arm's geometry, the target path, the series' styles); :meth:`RecordingStreamer.send` then
sends the rows ``[start, stop)`` of the growing :class:`~ftcontrol.sim.trace.RunTrace`
with one ``send_columns`` per entity, and :meth:`RecordingStreamer.finish` the closing
properties (``complete``, ``control_steps``) and, for an interrupted run, the ERROR entry
:data:`INCOMPLETE_MESSAGE`. Each chunk is flushed to the file while the next one is
simulated (on the recording thread of :mod:`ftcontrol.io.rerun_flush`, waited for before
the next chunk is sent), so a process killed (even with SIGKILL) loses at most the chunk being
simulated; Rerun reads a file without its footer.

What a chunk costs is the number of Rerun calls more than its data: the columns are built
in Arrow memory straight from numpy (:mod:`ftcontrol.io.rerun_columns`), the per-joint
plots are one multi-series entity each, the body poses are replayed in one compiled call
(:mod:`ftcontrol.io.rerun_replay`), and what is the same for every run (the arm's
geometry, the blueprint's layout, the styles) is built once per process and re-sent
(:mod:`ftcontrol.io.rerun_cache`, :mod:`ftcontrol.io.rerun_view`).

The entities are those of :data:`ftcontrol.io.rerun_log.ENTITY_PATHS`; a whole run written
at once (:func:`ftcontrol.io.rerun_log.write_recording`) is one chunk of this streamer, so
a streamed and a batch recording hold the same data.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io import rerun_columns as cols
from ftcontrol.io.blueprint import TIMELINE, ViewSphere, frame_sphere, send_failure_marks, view_sphere
from ftcontrol.io.rerun_cache import static_chunk
from ftcontrol.io.rerun_events import detection_text, failure_text
from ftcontrol.io.rerun_flush import FILE_FLUSH_TIMEOUT, RecordingSink, RecordingWriteError, release_recordings
from ftcontrol.io.rerun_replay import PoseReplay
from ftcontrol.io.rerun_trace import TRACE_ENTITY, TRACE_STRIDE, trace_pieces
from ftcontrol.io.rerun_view import BlueprintSender
from ftcontrol.io.rerun_arm import (
    arm_body_ids, body_entities, framing_points, label_style, moving_bodies, replay_kinematics, send_model_geometry,
)
from ftcontrol.sim.trace import FailureEvent, RunTrace

__all__ = ["APPLICATION_ID", "INCOMPLETE_MESSAGE", "TRACE_STRIDE", "RecordingStreamer", "RecordingWriteError", "detection_text",
           "failure_text"]

FloatArray = NDArray[np.float64]

APPLICATION_ID = "ftcontrol"
"""Rerun application id of every recording written here."""

INCOMPLETE_MESSAGE = "run interrupted: recording incomplete"
"""Text of the ERROR entry written at the last time of an incomplete run."""

_PROPERTY_ENTITY = "/__properties/ftcontrol"
"""Where ``RecordingStream.send_property("ftcontrol", ...)`` logs (statically)."""

# A qualitative palette (Tableau 10) for per-joint series, as RGB.
_PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
_EE_COLOR = (255, 210, 0)
_TARGET_COLOR = (0, 200, 255)
_TARGET_PATH_COLOR = (120, 200, 255)
_TRACE_COLOR = (255, 170, 0)
_FAILURE_COLOR = (230, 20, 20)


def _joint_color(i: int) -> tuple[int, int, int]:
    return _PALETTE[i % len(_PALETTE)]


def _f64(a: Any) -> FloatArray:
    return np.asarray(a, dtype=np.float64)


def _finite_rows(pts: FloatArray) -> NDArray[np.int64] | None:
    """The rows of ``pts`` without NaN or inf, or None when that is all of them."""
    if np.isfinite(pts).all():
        return None
    return np.flatnonzero(np.isfinite(pts).all(axis=1))


class RecordingStreamer:
    """Send one run to a recording file (and a live viewer) chunk by chunk.

    Set :attr:`defer_release` to call :meth:`release` yourself once the file is complete
    (the helper process of :mod:`ftcontrol.io.recorder` does, after answering).

    Args:
        path: the ``.rrd`` file (its folder is created), or None for a live-only stream.
        model, model_path, kinematics: the compiled model, its MJCF file, the arm.
        recording_name: the name shown in the viewer.
        target_path_points: ``(K, 3)`` points of the target path, drawn statically (None:
            the target positions of the first chunk).
        expected_steps: control steps of the whole run (not used here: the helper process of
            :mod:`ftcontrol.io.recorder`, given the same arguments, sizes its copy of the trace
            with it).
        geometry: log the arm's geometry and body poses.
        live: an extra sink (``rr.GrpcSink``) streaming to a viewer, or None.
    """

    defer_release = False

    def __init__(
        self,
        path: Path | None,
        *,
        model: mujoco.MjModel,
        model_path: Path,
        kinematics: ArmKinematics,
        recording_name: str,
        target_path_points: np.ndarray | None = None,
        expected_steps: int = 0,
        geometry: bool = True,
        live: Any = None,
    ) -> None:
        self.model, self.kin, self.geometry = model, kinematics, geometry
        self.names = tuple(kinematics.joint_names)
        self.model_path = model_path
        self.path_points = target_path_points
        self._trace_end: int | None = None  # the last row of the trace sent
        reach = float(kinematics.reach)
        self.marker_radius = max(0.01, 0.012 * reach)
        self.failure_radius = max(0.08, 0.035 * reach)
        self.has_ori = bool(kinematics.task.has_orientation)
        self._styled: set[str] = set()
        self._pending: list[Any] = []  # static chunks of styles, sent with the chunk's data (_send_styles)
        self._events_sent: set[tuple[str, str]] = set()
        self._last_time: float | None = None
        # the batcher writes what was sent within 8 ms (not 200): the file grows as the chunks
        # are sent, and a full disk fails a write of data, not the footer at the end (where
        # Rerun 0.41 waits forever for its file writer), at about 2 % of the simulation's time
        self.rec = rr.RecordingStream(APPLICATION_ID, batcher_config=rr.ChunkBatcherConfig.LOW_LATENCY())
        self.rec.set_log_tick_enabled(False)
        self.rec.set_log_time_enabled(False)
        sinks: list[Any] = []
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(path)))
        if live is not None:
            sinks.append(live)
        self.rec.set_sinks(*sinks)
        # a vanished viewer must not block the run, nor a file writer stuck on a full disk
        self._sink = RecordingSink(self.rec, path, 10.0 if live is not None else FILE_FLUSH_TIMEOUT)
        self._io = self._sink.io  # flushes, the camera and the closing, off the simulating thread
        self.sent = 0
        self.path = path
        self._moving = moving_bodies(model, kinematics)
        self._moving_ids = np.flatnonzero(self._moving)
        self._arm_ids = arm_body_ids(model, kinematics)
        self._replay = PoseReplay(model, kinematics.qpos_ids)
        self._bodies: list[str] = []
        self._frame_pts: list[FloatArray] = []  # what the 3D camera must show (arm over the run, path)
        self._framed: ViewSphere | None = None  # what the camera sent frames
        self._view_sent = False
        self._view_checked = 0  # how many of _frame_pts the last look at the camera saw
        self._record: RunTrace | None = None  # the trace sent (its rows [0, sent)), for the marks' spans
        self._failures: dict[str, tuple[float, float]] = {}  # joint -> (failure, detection) time
        self._view = BlueprintSender(self.rec, APPLICATION_ID, has_orientation=self.has_ori)
        self._send = cols.sender(self.rec)
        self._log_static = cols.static_logger(self.rec)
        self._header(recording_name)

    # ------------------------------------------------------------------ static part
    def _header(self, recording_name: str) -> None:
        rec = self.rec
        rec.send_recording_name(recording_name)
        self._properties(complete=False, steps=0)  # the blueprint goes with the first chunk (framed on it)
        self._log_static("world", cols.static_batches(("world",), lambda: rr.ViewCoordinates.RIGHT_HAND_Z_UP))

    def _properties(self, *, complete: bool, steps: int) -> None:
        """The recording's ``ftcontrol`` property (what :func:`~ftcontrol.io.rerun_read` reads back)."""
        self._log_static(_PROPERTY_ENTITY, cols.any_values(
            model_path=str(self.model_path), site=self.kin.site_name, task=str(self.kin.task),
            joints=",".join(self.names), control_steps=int(steps), complete=bool(complete)))

    def _first_chunk(self, record: RunTrace, start: int, stop: int, replay: Any) -> None:
        """Geometry, static bodies and target path (once, with the first rows; ``replay``:
        the chunk's body poses, whose first row places the bodies no arm joint moves)."""
        log = self._log_static
        if self.geometry:
            self._bodies = send_model_geometry(self.rec, self.model)
            if replay.rows.size:
                fixed = np.flatnonzero(~self._moving)
                columns = cols.many_transforms3d(replay.xpos[:1, fixed].transpose(1, 0, 2),
                                                 replay.xquat_xyzw[:1, fixed].transpose(1, 0, 2))
                for b, body_columns in zip(fixed, columns):
                    log(self._bodies[b], cols.batches_of(body_columns))
        elif not self._bodies:
            self._bodies = body_entities(self.model)
        pts = _f64(record.target_pos[start:stop] if self.path_points is None else self.path_points).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if pts.shape[0] >= 2:
            style = cols.static_batches(("target_path",), lambda: rr.LineStrips3D.from_fields(
                colors=[_TARGET_PATH_COLOR], radii=rr.Radius.ui_points(1.5)))
            log("world/target_path", [*cols.batches_of(cols.strips3d(pts, [pts.shape[0]])), *style])
        elif pts.shape[0] == 1:
            radius = self.marker_radius
            style = cols.static_batches(("target_point", radius), lambda: rr.Points3D.from_fields(
                colors=[_TARGET_PATH_COLOR], radii=radius))
            log("world/target_path", [*cols.batches_of(cols.points3d(pts)), *style])
        self._frame_pts.append(pts)

    def _send_view(self) -> None:
        """The blueprint (the first time), its 3D camera framed on the arm and path seen so far;
        after that a new camera only once that one no longer frames them
        (:meth:`~ftcontrol.io.blueprint.ViewSphere.still_frames`: every point still in view, the
        arm not much smaller), which the first chunk's camera mostly does for the whole run
        (sent on the recording thread: building it waits for the blueprint's own stream)."""
        if self._view_sent and len(self._frame_pts) == self._view_checked:
            return  # no new points since the last look (the closing part after the last chunk)
        self._view_checked = len(self._frame_pts)
        pts = np.concatenate(self._frame_pts, axis=0) if self._frame_pts else np.empty((0, 3))
        sphere = view_sphere(pts)
        if self._view_sent and (sphere is None or self._framed is not None and self._framed.still_frames(sphere)):
            return
        self._view_sent, self._framed = True, sphere
        framing = frame_sphere(sphere)
        self._io.submit(lambda: self._view.reframe(framing))

    def _send_marks(self) -> None:
        """Vertical failure marks (lock, and detection when later) on every time-series plot,
        each spanning its plot's data of the rows sent."""
        rec, n = self._record, self.sent
        if self._failures and rec is not None:
            fails = [(j, t, d) for j, (t, d) in sorted(self._failures.items(), key=lambda x: x[1])]
            spans = {"w": [rec.w[:n], rec.min_r[:n]], "tracking": [rec.pos_err[:n], rec.ori_err[:n]], "q": [rec.q[:n]]}
            send_failure_marks(self.rec, fails, spans, style=self._style)

    def _style(self, entity: str, key: Hashable, make: Callable[[], Any]) -> None:
        """Log the archetype ``make()`` as the entity's static style, once per recording
        (built once per process and ``key``: :func:`~ftcontrol.io.rerun_columns.static_batches`)."""
        if entity not in self._styled:
            self._styled.add(entity)
            try:
                self._pending.append(static_chunk(entity, key, lambda: cols.static_batches(key, make)))
            except (AttributeError, TypeError, ValueError):  # not this SDK's chunk API: one log
                self._log_static(entity, cols.static_batches(key, make))

    def _send_styles(self) -> None:
        """The styles of the entities new in this chunk, in one call."""
        if self._pending:
            chunks, self._pending = self._pending, []
            rr.send_chunks(chunks, recording=self.rec)

    # ------------------------------------------------------------------ chunks
    def send(self, record: RunTrace, start: int, stop: int, events: Sequence[FailureEvent] = (), *,
             flush: bool = True) -> None:
        """Send rows ``[start, stop)`` of ``record`` (and the failure events known so far),
        then flush them in the background (``flush=False``: the last rows, which
        :meth:`finish` flushes)."""
        if stop <= start:
            return
        # the previous chunk's flush started a chunk of simulation ago: wait until it is done
        # (on disk: a kill loses at most the chunk being written), then send this one
        self._sink.wait()
        t = _f64(record.t)
        first = start == 0 or self._last_time is None
        replay = replay_kinematics(self.model, self.kin, _f64(record.q[start:stop]), self._replay)
        if first:
            self._first_chunk(record, start, stop, replay)
        tc = t[start:stop]
        index = cols.TimeIndex(TIMELINE, tc)  # shared by every entity with a row per step
        self._frame_pts.append(framing_points(self.model, self.kin, replay, _f64(record.ee_pos[start:stop]), samples=8,
                                              body_ids=self._arm_ids))
        self._send_view()
        if self.geometry:
            self._send_bodies(replay, tc, index)
        self._send_points(record, start, stop, tc, index)
        self._send_failures(events, replay, tc)
        self._send_series(record, start, stop, index)
        self._send_styles()
        self._last_time = float(tc[-1])
        self.sent = stop
        self._record = record
        if flush:
            self._sink.start_flush()  # written while the next chunk is simulated

    def _rows_index(self, tc: FloatArray, index: cols.TimeIndex, rows: NDArray[np.int64] | None) -> cols.TimeIndex:
        """The time index of ``rows`` of the chunk (the shared one for every row: None)."""
        return index if rows is None or rows.size == tc.size else cols.TimeIndex(TIMELINE, tc[rows])

    def _send_bodies(self, replay: Any, tc: FloatArray, index: cols.TimeIndex) -> None:
        if not replay.rows.size:
            return
        bi = self._rows_index(tc, index, replay.rows)
        moving = self._moving_ids
        columns = cols.many_transforms3d(replay.xpos.transpose(1, 0, 2)[moving], replay.xquat_xyzw.transpose(1, 0, 2)[moving])
        for b, body_columns in zip(moving, columns):
            self._send(self._bodies[b], bi, body_columns)

    def _send_points(self, record: RunTrace, start: int, stop: int, tc: FloatArray, index: cols.TimeIndex) -> None:
        for entity, arr, color, radius in (
            ("world/ee", record.ee_pos, _EE_COLOR, self.marker_radius),
            ("world/target", record.target_pos, _TARGET_COLOR, self.marker_radius * 0.8),
        ):
            pts = _f64(arr[start:stop])
            ok = _finite_rows(pts)
            if ok is None or ok.size:
                self._style(entity, ("points", color, radius), lambda: rr.Points3D.from_fields(colors=[color], radii=radius))
                self._send(entity, self._rows_index(tc, index, ok), cols.points3d(pts if ok is None else pts[ok]))
        self._send_trace(_f64(record.ee_pos), _f64(record.t), start, stop)

    def _send_trace(self, ee: FloatArray, t: FloatArray, start: int, stop: int) -> None:
        """The end-effector trace's pieces (:mod:`ftcontrol.io.rerun_trace`)."""
        finite = None if np.isfinite(ee[:stop]).all() else np.asarray(np.isfinite(ee[:stop]).all(axis=1))
        pieces = trace_pieces(finite, start, stop, self._trace_end)
        if pieces.ends.size:
            self._trace_end = int(pieces.ends[-1])
            self._style(TRACE_ENTITY, ("trace",), lambda: rr.LineStrips3D.from_fields(colors=[_TRACE_COLOR],
                                                                                   radii=rr.Radius.ui_points(2.0)))
            self._send(TRACE_ENTITY, cols.TimeIndex(TIMELINE, t[pieces.ends]), cols.strips3d(ee[pieces.points], pieces.lengths))

    def _send_failures(self, events: Sequence[FailureEvent], replay: Any, tc: FloatArray) -> None:
        n, last = len(self.names), float(tc[-1])
        times: list[float] = []
        texts: list[str] = []
        for ev in events:
            if (ev.joint, "fail") not in self._events_sent:
                self._events_sent.add((ev.joint, "fail"))
                r_txt = f"{ev.r_at_failure:.2f}" if math.isfinite(ev.r_at_failure) else "n/a"
                times.append(float(ev.time))
                texts.append(failure_text(ev, r_txt))
            delayed = not math.isclose(ev.detected_time, ev.time, rel_tol=0.0, abs_tol=1e-9)
            if delayed and ev.detected_time <= last + 1e-9 and (ev.joint, "detect") not in self._events_sent:
                self._events_sent.add((ev.joint, "detect"))
                times.append(float(ev.detected_time))
                texts.append(detection_text(ev))
            sel = replay.rows[tc[replay.rows] >= ev.time - 1e-9]
            if 0 <= ev.index < n and sel.size:
                anchor = replay.xanchor[np.searchsorted(replay.rows, sel), ev.index]
                entity = f"world/failures/{ev.joint}"
                radius = self.failure_radius
                self._style(entity, ("failure", radius), lambda: rr.Points3D.from_fields(colors=[_FAILURE_COLOR], radii=radius))
                at = cols.TimeIndex(TIMELINE, tc[sel])
                self._send(entity, at, cols.points3d(anchor))
                # the label above the sphere, in white (readable on the red sphere and on the arm)
                label, text = f"{entity}/label", f"{ev.joint} {ev.mode}"
                self._style(label, ("label", text), lambda: label_style(text))
                self._send(label, at, cols.points3d(anchor + np.array([0.0, 0.0, 1.6 * radius])))
            self._failures[ev.joint] = (float(ev.time), float(ev.detected_time))
        self._send_events(times, texts, ["WARN"] * len(times))

    def _send_events(self, times: list[float], texts: list[str], levels: list[str]) -> None:
        if times:
            order = np.argsort(np.asarray(times), kind="stable")
            self._send("events", cols.TimeIndex(TIMELINE, np.asarray(times)[order]),
                       cols.text_log([texts[i] for i in order], [levels[i] for i in order]))

    def _series(self, record: RunTrace, a: int, b: int) -> list[tuple[str, Any, list[str], list[tuple[int, int, int]], bool]]:
        """``(entity, values, legend names, colours, step)`` of each plotted series entity."""
        joint_colors = [_joint_color(i) for i in range(len(self.names))]
        out: list[tuple[str, Any, list[str], list[tuple[int, int, int]], bool]] = [
            ("joints/q", record.q[a:b], list(self.names), joint_colors, False),
            ("measures/r", record.r[a:b], [f"r {j}" for j in self.names], joint_colors, False),
            ("measures/w", record.w[a:b], ["w"], [(31, 119, 180)], False),
            ("measures/min_r", record.min_r[a:b], ["min r"], [(214, 39, 40)], False),
            ("tracking/position_error", record.pos_err[a:b], ["position error (m)"], [(44, 160, 44)], False),
        ]
        ori = _f64(record.ori_err[a:b])
        if self.has_ori and np.any(np.isfinite(ori)) or "tracking/orientation_error" in self._styled:
            out.append(("tracking/orientation_error", ori, ["orientation error (rad)"], [(148, 103, 189)], False))
        out.append(("controller/slack", record.slack[a:b], ["slack (task relaxed)"], [(255, 127, 14)], True))
        return out

    def _send_series(self, record: RunTrace, a: int, b: int, index: cols.TimeIndex) -> None:
        """Each plot's series: one entity per quantity (``values`` ``(T,)``, or ``(T, k)`` for
        ``k`` series, one legend entry each: ``names[i]`` in ``colors[i]``)."""
        series = self._series(record, a, b)
        columns = cols.many_scalars([values for _, values, _, _, _ in series])
        for (entity, _, names, colors, step), entity_columns in zip(series, columns):
            self._style(entity, ("series", tuple(names), tuple(colors), step), lambda: rr.SeriesLines(
                names=names, colors=colors, widths=[1.5] * len(names),
                interpolation_mode=rr.components.InterpolationMode.StepAfter if step else None))
            self._send(entity, index, entity_columns)

    # ------------------------------------------------------------------ end
    def finish(self, *, complete: bool, steps: int, wait: bool = True) -> None:
        """Closing properties, the incomplete marker (if not ``complete``), flush, close.

        With ``wait=False`` the last flush and the closing of the file (its footer) go on in
        a thread while the caller carries on (the GIL is free while Rerun writes):
        :meth:`wait` returns once the file is complete (and raises what writing it raised).
        """
        try:
            self._properties(complete=complete, steps=steps)
            self._send_view()
            self._send_marks()
            if not complete:
                self._send_events([self._last_time if self._last_time is not None else 0.0], [INCOMPLETE_MESSAGE],
                                  ["ERROR"])
            self._send_styles()
        except BaseException:
            self._close_file()
            raise
        if wait:
            self._close_file()
        else:
            self._io.submit(self._finalize)  # after the flushes and the camera submitted before

    def wait(self) -> None:
        """Wait until the file written by ``finish(wait=False)`` is complete (and raise what
        writing it raised)."""
        self._sink.wait()

    def _finalize(self) -> None:
        """The last flush and the file's closing (its footer), on the recording thread; then
        the blueprint stream's and earlier streams' release (:meth:`release`), unless
        :attr:`defer_release`."""
        try:
            if self._sink.failed is None:
                self._sink.flush()
        finally:
            self._sink.close(release=False)
            if not self.defer_release:
                self.release()

    @property
    def failed(self) -> bool:
        """Whether writing the file failed (its stream is then left open, never released)."""
        return self._sink.failed is not None

    def release(self) -> None:
        """Drop the blueprint stream and free the streams of earlier runs (after the file is
        complete: what nothing waits for)."""
        self._view.close()
        if not self.failed:
            release_recordings()

    def _close_file(self) -> None:
        try:
            self._sink.wait()  # every call submitted so far has run
        finally:
            self._finalize()

    def close(self) -> None:
        """Flush what was sent and close the sinks (no closing properties)."""
        self._close_file()
