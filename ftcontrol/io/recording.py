"""Write a run to a Rerun recording (``.rrd``) while it is simulated, on the Rerun SDK's public API.

One interface, used by every command that records (``run``, ``compare``, campaigns that
log, the examples)::

    sink = open_recording(RecordingMeta(model=..., model_path=..., kinematics=...,
                                        recording_name=...), path)
    sink.append(trace, start, stop, events)   # rows [start, stop) of the growing trace
    sink.close(complete=True)                 # closing properties; the file's footer

:func:`write_recording` is one :meth:`RunRecording.append` of the whole run, so a run
streamed chunk by chunk and one written at once hold the same data.

The recording is on one timeline ``sim_time`` (a duration, seconds of simulated time); its
entities are :data:`~ftcontrol.io.recording_schema.ENTITY_PATHS`:

* at the start, statically: the recording's name and ``ftcontrol`` property, the world's
  view coordinates; with the first rows the arm's geometry (:mod:`ftcontrol.io.rerun_arm`,
  built once per process), the pose of each body no arm joint moves, the target path, and
  the blueprint (:func:`~ftcontrol.io.blueprint.make_blueprint`, its camera framed on the
  arm and the path, sent again only when the arm leaves that camera's view);
* with each :meth:`~RunRecording.append`, one ``send_columns`` per entity: every moving
  body's pose (replayed ``mj_kinematics`` of ``trace.q``), the end effector, the target,
  the trace's pieces (:mod:`ftcontrol.io.rerun_trace`), a red marker at each failed joint,
  the time series (one entity per quantity, the per-joint ones one series per joint) and
  the failure events as text logs; then a flush, so that a process killed (even by SIGKILL)
  loses at most the rows not appended yet (Rerun reads a file without its footer);
* at :meth:`~RunRecording.close`: the closing property (``complete``, ``control_steps``),
  a vertical mark at each failure (and delayed detection) on every plot, for an
  interrupted run the ERROR entry :data:`~ftcontrol.io.recording_schema.INCOMPLETE_MESSAGE`.

A file that cannot be written (full disk, folder gone) is a :class:`RecordingWriteError`
(one line), never a hang: flushes wait in steps of a second and give up once the disk is
full; a stream whose writer died is left open, never closed (its closing would wait for
that writer forever).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io.blueprint import PLOTS, make_blueprint
from ftcontrol.io.camera import ViewSphere, frame_sphere, view_sphere
from ftcontrol.io.recording_schema import APPLICATION_ID, INCOMPLETE_MESSAGE, PROPERTY, TIMELINE
from ftcontrol.io.rerun_arm import body_entities, log_arm_geometry
from ftcontrol.io.rerun_events import detection_text, failure_text
from ftcontrol.io.rerun_replay import (PoseReplay, Replay, arm_body_ids, framing_points, jointed_bodies, moving_bodies,
                                      replay_kinematics)
from ftcontrol.io.rerun_trace import TRACE_ENTITY, trace_pieces
from ftcontrol.sim.trace import FailureEvent, RunTrace

__all__ = ["FLUSH_TIMEOUT", "RecordingMeta", "RecordingWriteError", "RunRecording", "disk_is_full", "open_recording",
           "release_streams", "write_recording"]

FloatArray = NDArray[np.float64]

FLUSH_TIMEOUT = 300.0
"""Seconds a flush of a recording file may take before its writer is judged stuck (10 s
with a live viewer: a vanished viewer must not hold the run)."""

_PALETTE: tuple[tuple[int, int, int], ...] = (  # Tableau 10, for per-joint series
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
_EE_COLOR, _TARGET_COLOR, _PATH_COLOR = (255, 210, 0), (0, 200, 255), (120, 200, 255)
_TRACE_COLOR, _FAILURE_COLOR, _LOCK_COLOR, _DETECT_COLOR = (255, 170, 0), (230, 20, 20), (230, 20, 20), (255, 150, 40)
_ABANDONED: list[Any] = []  # streams whose file writer died: never closed nor dropped


def _abandon(stream: rr.RecordingStream) -> None:
    """Keep ``stream`` (its file writer died) alive for the rest of the process: Rerun's
    ``RecordingStream.__del__`` and its sweep of orphaned streams flush them, and a flush of
    a stream whose writer died never returns, so the stream must never be dropped, not even
    when the interpreter clears the modules at exit. A strong reference from C
    (``Py_IncRef``, CPython's public C API) is one the interpreter never releases; Rerun's
    own shutdown handler (which flushes every stream) is unregistered."""
    import ctypes

    _ABANDONED.append(stream)
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(stream))
    rr.unregister_shutdown()


class RecordingWriteError(OSError):
    """The recording could not be written (the disk is full, the folder went away): one line,
    not a traceback; the run's summary still says what was simulated."""


def disk_is_full(path: str | Path, reserve: int = 1 << 20) -> bool:
    """Whether the file system of the file ``path`` has less than ``reserve`` bytes free (or its folder is gone)."""
    try:
        st = os.statvfs(Path(path).parent)
    except OSError:
        return True
    return st.f_bavail * st.f_frsize < reserve


@dataclass(frozen=True)
class RecordingMeta:
    """What a run recording is of (everything but the rows).

    Attributes:
        model, model_path, kinematics: the compiled model, its MJCF file, the arm.
        recording_name: the name shown in the viewer.
        target_path_points: ``(K, 3)`` points of the target path, drawn statically (None:
            the target positions of the first rows appended).
        geometry: log the arm's geometry and body poses.
    """

    model: mujoco.MjModel
    model_path: Path
    kinematics: ArmKinematics
    recording_name: str
    target_path_points: np.ndarray | None = None
    geometry: bool = True


def open_recording(meta: RecordingMeta, path: Path | None, *, live: str | None = None) -> RunRecording:
    """A recording of ``meta``'s run streamed to the file ``path`` (its folder is created)
    and/or to the viewer at the URL ``live`` (``rerun+http://host:port/proxy``)."""
    release_streams()
    return RunRecording(meta, path, live)


def release_streams() -> None:
    """Free the streams of earlier recordings that nothing refers to any more: Rerun keeps
    every stream made (two threads each, and the blueprint's) until ``rr.init``, which is
    called here without making a global recording (the caller's global recording is kept).
    Skipped once a stream was abandoned: ``rr.init`` flushes every stream, and a flush of
    one whose writer died never returns."""
    if _ABANDONED:
        return
    keep = rr.get_global_data_recording()
    rr.init(APPLICATION_ID, init_logging=False)
    if keep is not None:
        rr.set_global_data_recording(keep)


def _f64(a: Any) -> FloatArray:
    return np.asarray(a, dtype=np.float64)


class RunRecording:
    """One run's recording stream (see :func:`open_recording`); :attr:`sent` rows appended so far."""

    def __init__(self, meta: RecordingMeta, path: Path | None, live: str | None = None) -> None:
        self.meta, self.path, self.sent = meta, None if path is None else Path(path), 0
        kin, model = meta.kinematics, meta.model
        self.names = tuple(kin.joint_names)
        reach = float(kin.reach)
        self._marker, self._failure_radius = max(0.01, 0.012 * reach), max(0.08, 0.035 * reach)
        self._arm_ids = arm_body_ids(model, kin)
        self._bodies = body_entities(model)
        self._pose: tuple[bool, PoseReplay, NDArray[np.intp]] | None = None  # chosen at the first append
        self._styled: set[str] = set()
        self._events: set[tuple[str, str]] = set()
        self._failures: dict[str, tuple[float, float]] = {}
        self._trace_end: int | None = None
        self._last_time: float | None = None
        self._record: RunTrace | None = None
        self._frame_pts: list[FloatArray] = []
        self._framed: ViewSphere | None = None
        self._blueprint_sent = False
        self._extra_views: tuple[Any, ...] = ()
        self.failed: RecordingWriteError | None = None
        self._timeout = FLUSH_TIMEOUT if live is None else 10.0
        rec = self.rec = rr.RecordingStream(APPLICATION_ID)
        sinks: list[Any] = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.path)))
        if live is not None:
            sinks.append(rr.GrpcSink(live))
        rec.set_sinks(*sinks)
        rec.send_recording_name(meta.recording_name)
        self._properties(complete=False, steps=0)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # ------------------------------------------------------------------ helpers
    def _properties(self, *, complete: bool, steps: int) -> None:
        kin = self.meta.kinematics
        self.rec.send_property(PROPERTY, rr.AnyValues(
            model_path=str(self.meta.model_path), site=kin.site_name, task=str(kin.task), joints=",".join(self.names),
            control_steps=int(steps), complete=bool(complete)))

    def _style(self, entity: str, archetype: Any) -> None:
        """Log ``archetype`` (colours, radii, names) statically at ``entity``, once per recording."""
        if entity not in self._styled:
            self._styled.add(entity)
            self.rec.log(entity, archetype, static=True)

    def _send(self, entity: str, times: FloatArray, columns: Any) -> None:
        self.rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=times)], columns=columns)

    def _points(self, entity: str, times: FloatArray, pts: FloatArray) -> None:
        self._send(entity, times, rr.Points3D.columns(positions=pts))

    # ------------------------------------------------------------------ rows
    def append(self, trace: RunTrace, start: int, stop: int, events: Sequence[FailureEvent] = (), *,
               flush: bool = True) -> None:
        """Send rows ``[start, stop)`` of ``trace`` and the failure events known so far, then
        flush them to the file (``flush=False``: left to the next flush, e.g. :meth:`close`'s).

        Raises:
            RecordingWriteError: the file cannot be written.
        """
        if self.failed is not None:
            raise self.failed
        if stop <= start:
            return
        t = _f64(trace.t)
        tc = t[start:stop]
        if self._pose is None:  # once: a trace's columns are allocated once (RunTrace.allocate)
            # every coordinate of the physics where the trace has them (the viewer never shows a pose the
            # physics did not have: a held base, a passive finger); else the arm's joints, the rest at qpos0
            model, kin = self.meta.model, self.meta.kinematics
            whole = trace.qpos.shape[1:] == (model.nq,) and trace.qpos.shape[0] >= stop
            self._pose = ((True, PoseReplay(model, np.arange(model.nq)), np.flatnonzero(jointed_bodies(model))) if whole
                          else (False, PoseReplay(model, kin.qpos_ids), np.flatnonzero(moving_bodies(model, kin))))
        whole, replayer, moving = self._pose
        coords = trace.qpos if whole else trace.q
        replay = replay_kinematics(self.meta.model, self.meta.kinematics, _f64(coords[start:stop]), replayer)
        if self._last_time is None:
            self._first_rows(trace, start, stop, replay, moving)
        self._frame_pts.append(framing_points(replay, self._arm_ids, _f64(trace.ee_pos[start:stop]), samples=8))
        self._send_view()
        if self.meta.geometry and replay.rows.size:
            bt = tc[replay.rows]
            for b in moving:
                self._send(self._bodies[b], bt, rr.Transform3D.columns(translation=replay.xpos[:, b],
                                                                      quaternion=replay.xquat_xyzw[:, b]))
        for entity, arr, color, radius in (("world/ee", trace.ee_pos, _EE_COLOR, self._marker),
                                           ("world/target", trace.target_pos, _TARGET_COLOR, self._marker * 0.8)):
            pts = _f64(arr[start:stop])
            ok = np.isfinite(pts).all(axis=1)
            if ok.any():
                self._style(entity, rr.Points3D.from_fields(colors=[color], radii=radius))
                self._points(entity, tc[ok], pts[ok])
        self._send_trace(_f64(trace.ee_pos), t, start, stop)
        self._send_failures(events, replay, tc)
        self._send_series(trace, start, stop, tc)
        self._last_time, self.sent, self._record = float(tc[-1]), stop, trace
        if flush:
            self._flush()

    def _first_rows(self, trace: RunTrace, start: int, stop: int, replay: Replay, moving: NDArray[np.intp]) -> None:
        """The arm's geometry, the poses of the bodies not in ``moving`` and the target path (once)."""
        model, rec = self.meta.model, self.rec
        if self.meta.geometry:
            log_arm_geometry(rec, model)
            if replay.rows.size:
                for b in np.setdiff1d(np.arange(model.nbody), moving):
                    rec.log(self._bodies[b], rr.Transform3D(translation=replay.xpos[0, b],
                                                            quaternion=replay.xquat_xyzw[0, b]), static=True)
        given = self.meta.target_path_points
        pts = _f64(trace.target_pos[start:stop] if given is None else given).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if pts.shape[0] >= 2:
            rec.log("world/target_path", rr.LineStrips3D([pts], colors=[_PATH_COLOR], radii=rr.Radius.ui_points(1.5)),
                    static=True)
        elif pts.shape[0] == 1:
            rec.log("world/target_path", rr.Points3D(pts, colors=[_PATH_COLOR], radii=self._marker), static=True)
        self._frame_pts.append(pts)

    def _send_view(self) -> None:
        """The blueprint, its camera framed on the arm and path seen so far; sent again only
        once that camera no longer frames them (:meth:`~ftcontrol.io.camera.ViewSphere.still_frames`)."""
        sphere = view_sphere(np.concatenate(self._frame_pts, axis=0))
        if self._blueprint_sent and (sphere is None or self._framed is not None and self._framed.still_frames(sphere)):
            return
        self._blueprint_sent, self._framed = True, sphere
        blueprint = make_blueprint(has_orientation=self.meta.kinematics.task.has_orientation, framing=frame_sphere(sphere),
                                   extra_views=self._extra_views)
        rr.send_blueprint(blueprint, make_active=True, make_default=True, recording=self.rec)

    def _send_trace(self, ee: FloatArray, t: FloatArray, start: int, stop: int) -> None:
        finite = np.asarray(np.isfinite(ee[:stop]).all(axis=1), dtype=bool)
        pieces = trace_pieces(None if finite.all() else finite, start, stop, self._trace_end)
        if pieces.ends.size:
            self._trace_end = int(pieces.ends[-1])
            self._style(TRACE_ENTITY, rr.LineStrips3D.from_fields(colors=[_TRACE_COLOR], radii=rr.Radius.ui_points(2.0)))
            strips = np.split(ee[pieces.points], np.cumsum(pieces.lengths)[:-1])
            self._send(TRACE_ENTITY, t[pieces.ends], rr.LineStrips3D.columns(strips=strips))

    def _send_failures(self, events: Sequence[FailureEvent], replay: Replay, tc: FloatArray) -> None:
        """The events' text logs (each once) and a marker at each failed joint from its failure on."""
        last, entries = float(tc[-1]), []
        for ev in events:
            if (ev.joint, "fail") not in self._events:
                self._events.add((ev.joint, "fail"))
                r_txt = f"{ev.r_at_failure:.2f}" if math.isfinite(ev.r_at_failure) else "n/a"
                entries.append((float(ev.time), failure_text(ev, r_txt), "WARN"))
            delayed = not math.isclose(ev.detected_time, ev.time, rel_tol=0.0, abs_tol=1e-9)
            if delayed and ev.detected_time <= last + 1e-9 and (ev.joint, "detect") not in self._events:
                self._events.add((ev.joint, "detect"))
                entries.append((float(ev.detected_time), detection_text(ev), "WARN"))
            rows = replay.rows[tc[replay.rows] >= ev.time - 1e-9]
            if 0 <= ev.index < len(self.names) and rows.size:
                anchor = replay.xanchor[np.searchsorted(replay.rows, rows), ev.index]
                entity, radius = f"world/failures/{ev.joint}", self._failure_radius
                self._style(entity, rr.Points3D.from_fields(colors=[_FAILURE_COLOR], radii=radius))
                self._points(entity, tc[rows], anchor)
                # the label above the sphere, in white (readable on the red sphere and on the arm)
                self._style(f"{entity}/label", rr.Points3D.from_fields(
                    colors=[(255, 255, 255)], radii=rr.Radius.ui_points(1.0), labels=[f"{ev.joint} {ev.mode}"],
                    show_labels=True))
                self._points(f"{entity}/label", tc[rows], anchor + np.array([0.0, 0.0, 1.6 * radius]))
            self._failures[ev.joint] = (float(ev.time), float(ev.detected_time))
        self._send_events(entries)

    def _send_events(self, entries: list[tuple[float, str, str]]) -> None:
        if entries:
            entries = sorted(entries, key=lambda e: e[0])
            self._send("events", np.array([e[0] for e in entries]),
                       rr.TextLog.columns(text=[e[1] for e in entries], level=[e[2] for e in entries]))

    def _send_series(self, trace: RunTrace, a: int, b: int, tc: FloatArray) -> None:
        """Each plotted quantity: one entity, one series per column (legend ``names[i]``)."""
        joints = [_PALETTE[i % len(_PALETTE)] for i in range(len(self.names))]
        series: list[tuple[str, Any, list[str], list[tuple[int, int, int]]]] = [
            ("joints/q", trace.q[a:b], list(self.names), joints),
            ("measures/r", trace.r[a:b], [f"r {j}" for j in self.names], joints),
            ("measures/w", trace.w[a:b], ["w"], [(31, 119, 180)]),
            ("measures/min_r", trace.min_r[a:b], ["min r"], [(214, 39, 40)]),
            ("tracking/position_error", trace.pos_err[a:b], ["position error (m)"], [(44, 160, 44)]),
        ]
        ori = _f64(trace.ori_err[a:b])
        if self.meta.kinematics.task.has_orientation and np.isfinite(ori).any() or "tracking/orientation_error" in self._styled:
            series.append(("tracking/orientation_error", ori, ["orientation error (rad)"], [(148, 103, 189)]))
        series.append(("controller/slack", trace.slack[a:b], ["slack (task relaxed)"], [(255, 127, 14)]))
        for entity, values, names, colors in series:
            step = rr.components.InterpolationMode.StepAfter if entity == "controller/slack" else None
            self._style(entity, rr.SeriesLines(names=names, colors=colors, widths=[1.5] * len(names),
                                               interpolation_mode=step))
            v = _f64(values)
            cols = rr.Scalars.columns(scalars=v.reshape(-1))
            self._send(entity, tc, cols if v.ndim == 1 else cols.partition([v.shape[1]] * v.shape[0]))

    def _send_marks(self) -> None:
        """A vertical line at each failure (and later detection) on every plot of
        :data:`~ftcontrol.io.blueprint.PLOTS`, spanning that plot's data (``r`` and ``slack``: [0, 1])."""
        rec, n = self._record, self.sent
        if not self._failures or rec is None:
            return
        spans = {"w": (rec.w[:n], rec.min_r[:n]), "tracking": (rec.pos_err[:n], rec.ori_err[:n]), "q": (rec.q[:n],)}
        for plot in PLOTS:
            lo, hi = (0.0, 1.0) if plot in ("r", "slack") else _span(spans[plot])
            for joint, (t_fail, t_det) in sorted(self._failures.items(), key=lambda x: x[1]):
                marks = [("locked", t_fail, _LOCK_COLOR)] + ([("detected", t_det, _DETECT_COLOR)] if t_det > t_fail + 1e-9 else [])
                for what, tm, color in marks:
                    entity = f"marks/{plot}/{joint}_{what}"
                    self._style(entity, rr.SeriesLines(names=f"{joint} {what}", colors=[color], widths=1.5,
                                                       aggregation_policy="minmax"))
                    self._send(entity, np.array([tm, tm]), rr.Scalars.columns(scalars=[lo, hi]))

    # ------------------------------------------------------------------ end
    def _flush(self) -> None:
        """Flush to the sinks in steps of a second; give up once the disk is full or the time-out passed."""
        waited = 0.0
        while True:
            step = min(1.0, self._timeout - waited)
            try:
                self.rec.flush(timeout_sec=step)
                return
            except RuntimeError as exc:
                waited += step
                stuck = "timed out" in str(exc)
                full = self.path is not None and disk_is_full(self.path)
                if stuck and waited < self._timeout and not full:
                    continue
                reason = ("the disk is full" if full or not stuck else
                          f"its writer did not finish a flush in {self._timeout:g} s")
                self.failed = RecordingWriteError(f"cannot write the recording {self.path}: {reason}"
                                                  + ("" if stuck or full else f" ({exc}; is the disk full?)"))
                _abandon(self.rec)  # its closing would wait forever for the dead writer
                raise self.failed from None

    def add_views(self, *views: Any) -> None:
        """Show more views (``rerun.blueprint`` views of entities logged on :attr:`rec`, e.g.
        the risk map's, :mod:`ftcontrol.io.rerun_risk`) in tabs under the 3D view: the
        blueprint is sent again with them (after the first :meth:`append`)."""
        self._extra_views = (*self._extra_views, *views)
        if self._frame_pts:
            self._blueprint_sent = False
            self._send_view()

    def close(self, *, complete: bool) -> None:
        """The closing property, the failure marks, the incomplete marker (if not ``complete``),
        the last flush and the file's footer.

        Raises:
            RecordingWriteError: the file cannot be written (the stream is then left open).
        """
        if self.failed is not None:
            raise self.failed
        self._properties(complete=complete, steps=self.sent)
        self._send_marks()
        if not complete:
            self._send_events([(self._last_time or 0.0, INCOMPLETE_MESSAGE, "ERROR")])
        self._flush()
        self.rec.disconnect()


def _span(values: Sequence[Any]) -> tuple[float, float]:
    """(min, max) of the finite entries (0, 1 if none; widened if flat; from 0 if all are
    positive; the top 5 % above the highest value)."""
    fin = [v[np.isfinite(v)] for v in (_f64(x).ravel() for x in values)]
    allv = np.concatenate(fin) if fin else np.empty(0)
    if allv.size == 0:
        return 0.0, 1.0
    lo, hi = float(allv.min()), float(allv.max())
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5 * max(abs(lo), 1.0), hi + 0.5 * max(abs(hi), 1.0)
    lo = min(lo, 0.0) if lo >= 0 else lo
    return lo, hi + 0.05 * (hi - lo)


def write_recording(path: Path, *, model: mujoco.MjModel, model_path: Path, kinematics: ArmKinematics, record: RunTrace,
                    recording_name: str, target_path_points: np.ndarray | None = None, complete: bool = True,
                    spawn: bool = False, geometry: bool = True) -> Path:
    """Write a whole run (``record``, trimmed: one row per control step) at once to the file
    ``path``: one :meth:`RunRecording.append` and :meth:`~RunRecording.close` (arguments as
    :class:`RecordingMeta`'s; ``complete=False``: the incomplete marker); ``spawn`` also opens
    it in the Rerun viewer (:func:`ftcontrol.io.rerun_live.spawn_viewer`). Returns ``path``."""
    path = Path(path)
    T = np.asarray(record.t).reshape(-1).size
    names = tuple(record.joint_names)
    if np.shape(record.q) != (T, len(names)):
        raise ValueError(f"record.q has shape {np.shape(record.q)}, expected ({T}, {len(names)}) (trim the record first)")
    if tuple(kinematics.joint_names) != names:
        raise ValueError(f"record joints {names} do not match the arm's joints {kinematics.joint_names}")
    meta = RecordingMeta(model, model_path, kinematics, recording_name, target_path_points, geometry)
    sink = open_recording(meta, path)
    sink.append(record, 0, T, record.failures, flush=False)
    sink.close(complete=complete)
    if spawn:
        from ftcontrol.io.rerun_live import spawn_viewer

        spawn_viewer(path)
    return path
