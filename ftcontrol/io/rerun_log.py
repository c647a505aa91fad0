"""Write one simulated run as a Rerun recording (``.rrd``) and read series back from it.

:func:`write_recording` turns a :class:`~ftcontrol.sim.trace.RunTrace` into a Rerun 0.41
recording on a single timeline ``sim_time`` (a duration, seconds of simulated time):

* the arm's geometry, logged once with :mod:`rerun_loader_mjcf` (meshes, primitives and
  textured planes of the MJCF model, each attached to its body's frame), and the pose of
  every body at every control step, computed by replaying ``mujoco.mj_kinematics`` on
  ``record.q`` (other coordinates at ``model.qpos0``) and sent in bulk;
* the target path (static), the end-effector trace growing over time, the current
  end-effector and target points, and a red marker on each failed joint from its failure on;
* the time series of the run (joint angles, the measures ``r_i``, ``w``, ``min r``, the
  tracking errors and the controller's slack flag), each sent with one ``send_columns``;
* the failure events (and an "incomplete" marker for an interrupted run) as text logs;
* a blueprint that opens on the 3D view beside the plots.

Every time-varying entity is sent column-wise (``rr.send_columns``), so writing a 20 s run
at 100 Hz of a 7-DOF arm takes a small fraction of a second. Each call uses its own
:class:`rerun.RecordingStream` (never the global one), so several recordings can be written
from one process or from worker processes.

The entity paths are listed in :data:`ENTITY_PATHS`; the layout is
:func:`ftcontrol.io.blueprint.make_blueprint`. :func:`read_series`, :func:`read_text_log`
and :func:`read_text_log_entries` (from :mod:`ftcontrol.io.rerun_read`, re-exported here)
read a written file back with the Rerun SDK's chunk reader.
"""
from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io.blueprint import MARK_ENTITY_PATHS, TIMELINE, make_blueprint, time_column
from ftcontrol.io.rerun_arm import ARM_ROOT, Replay, replay_kinematics, send_geometry, send_label, send_view
from ftcontrol.io.rerun_read import TextLogEntry, read_series, read_text_log, read_text_log_entries
from ftcontrol.sim.trace import RunTrace

__all__ = [
    "APPLICATION_ID",
    "ENTITY_PATHS",
    "INCOMPLETE_MESSAGE",
    "TIMELINE",
    "TextLogEntry",
    "make_blueprint",
    "read_series",
    "read_text_log",
    "read_text_log_entries",
    "spawn_viewer",
    "write_recording",
]

FloatArray = NDArray[np.float64]

APPLICATION_ID = "ftcontrol"
"""Rerun application id of every recording written here."""


ENTITY_PATHS: dict[str, str] = {
    "world": "3D space of the scene, world frame of the MuJoCo model (right-handed, Z up, metres); static view coordinates.",
    f"{ARM_ROOT}/visual_geometries/<body>/<geom>": (
        "static geometry of each visual geom of the model (Mesh3D for meshes, boxes and textured planes; "
        "Capsules3D / Cylinders3D / Ellipsoids3D for the other primitives), attached to its body's frame, "
        "logged by rerun-loader-mjcf"
    ),
    f"{ARM_ROOT}/bodies/<body>": (
        "Transform3D of each body in the world frame over sim_time (replayed mj_kinematics of record.q, "
        "other coordinates at qpos0); static for bodies the arm does not move"
    ),
    "world/target_path": "static LineStrips3D: the target path (the given path points, else record.target_pos)",
    "world/traced_path/seg<k>": (
        "LineStrips3D over sim_time: the end-effector trace up to the current time, split into consecutive "
        "segments seg0000, seg0001, ... (each grows during its time window and then stays), so the trace "
        "grows with the time cursor without re-sending the whole path at every step"
    ),
    "world/ee": "Points3D over sim_time: the end-effector site position (record.ee_pos)",
    "world/target": "Points3D over sim_time: the target position (record.target_pos)",
    "world/failures/<joint>": (
        "Points3D over sim_time: a red sphere at the anchor (xanchor) of each failed joint, from the time its "
        "brake engaged on"
    ),
    "joints/q/<joint>": "Scalars over sim_time: measured joint angle of each arm joint (rad)",
    "measures/r/<joint>": (
        "Scalars over sim_time: relative manipulability r_i of each joint over the joints the controller "
        "believes work (NaN once the joint is known to be locked)"
    ),
    "measures/w": "Scalars over sim_time: manipulability w of the working joints' Jacobian",
    "measures/min_r": "Scalars over sim_time: min over the working joints of r_i",
    "tracking/position_error": "Scalars over sim_time: end-effector position error norm (m)",
    "tracking/orientation_error": (
        "Scalars over sim_time: orientation error angle (rad); absent when the task has no orientation "
        "(all NaN)"
    ),
    "controller/slack": "Scalars over sim_time: 1 where the QP had to relax the task (infeasible step), else 0",
    "events": (
        "TextLog over sim_time: one WARN entry per failure (and one per detection when it is later), and an "
        "ERROR 'run interrupted: recording incomplete' at the last time of an incomplete run"
    ),
    **MARK_ENTITY_PATHS,
}
"""Every entity path written by :func:`write_recording`, with what it holds."""

# A qualitative palette (Tableau 10) for per-joint series, as RGB.
_PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)

_EE_COLOR = (255, 210, 0)
_TARGET_COLOR = (0, 200, 255)
_TARGET_PATH_COLOR = (120, 200, 255)
_TRACE_COLOR = (255, 170, 0)
_FAILURE_COLOR = (230, 20, 20)

INCOMPLETE_MESSAGE = "run interrupted: recording incomplete"
"""Text of the ERROR entry written at the last time of an incomplete run."""


def _joint_color(i: int) -> tuple[int, int, int]:
    return _PALETTE[i % len(_PALETTE)]


def _send_scalars(
    rec: rr.RecordingStream,
    entity: str,
    times: FloatArray,
    values: FloatArray,
    *,
    name: str,
    color: tuple[int, int, int],
    step: bool = False,
) -> None:
    """One scalar series: static SeriesLines style and all values in one ``send_columns``."""
    rec.log(
        entity,
        rr.SeriesLines(
            names=name,
            colors=[color],
            widths=1.5,
            interpolation_mode=rr.components.InterpolationMode.StepAfter if step else None,
        ),
        static=True,
    )
    rec.send_columns(
        entity,
        indexes=[time_column(times)],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
    )


def _rerun_executable() -> str:
    """The ``rerun`` CLI next to the running interpreter, else the one on ``PATH``."""
    local = Path(sys.executable).parent / "rerun"
    if local.is_file():
        return str(local)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the rerun viewer executable was not found (install rerun-sdk)")
    return found

def write_recording(
    path: Path,
    *,
    model: mujoco.MjModel,
    model_path: Path,
    kinematics: ArmKinematics,
    record: RunTrace,
    recording_name: str,
    target_path_points: np.ndarray | None = None,
    complete: bool = True,
    spawn: bool = False,
    geometry: bool = True,
) -> Path:
    """Write one run as a Rerun recording file.

    Args:
        path: output ``.rrd`` file (its directory is created).
        model: the compiled model the run was simulated on.
        model_path: the MJCF file it was compiled from (recorded as a property).
        kinematics: the arm (joint ids, qpos ids) the record's columns refer to.
        record: the run's series (trimmed: ``record.t`` has one entry per control step).
        recording_name: name shown for the recording in the viewer.
        target_path_points: ``(K, 3)`` points of the target path drawn statically; ``None``
            means ``record.target_pos``.
        complete: ``False`` for an interrupted run: an ERROR entry
            :data:`INCOMPLETE_MESSAGE` is logged at the last time.
        spawn: also open the written file in the Rerun viewer (a detached ``rerun PATH``
            process; this call does not wait for it).
        geometry: log the arm's geometry and body poses (``False`` leaves the arm out, e.g.
            to compare screenshots with and without it).

    Returns:
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(record.t, dtype=np.float64).reshape(-1)
    T = t.size
    names = tuple(record.joint_names)
    n = len(names)
    if np.asarray(record.q).shape != (T, n):
        raise ValueError(f"record.q has shape {np.shape(record.q)}, expected ({T}, {n}) (trim the record first)")
    if tuple(kinematics.joint_names) != names:
        raise ValueError(f"record joints {names} do not match the arm's joints {kinematics.joint_names}")
    t0 = float(t[0]) if T else 0.0
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.set_log_tick_enabled(False)
    rec.set_log_time_enabled(False)
    rec.save(path)
    try:
        _send_header(rec, record, kinematics, model_path, recording_name, complete)
        reach = float(kinematics.reach)
        marker_radius = max(0.01, 0.012 * reach)
        failure_radius = max(0.08, 0.035 * reach)
        replay = replay_kinematics(model, kinematics, np.asarray(record.q, dtype=np.float64))
        send_view(rec, model, kinematics, record, replay, target_path_points)  # blueprint, camera, failure marks
        if geometry:
            send_geometry(rec, model, replay, t, t0)
        _send_paths_and_points(rec, record, t, target_path_points, marker_radius)
        _send_failures(rec, record, replay, t, failure_radius, complete)
        _send_series(rec, record, t, names)
        rec.flush()
    finally:
        rec.disconnect()
    if spawn:
        spawn_viewer(path)
    return path


def _send_header(
    rec: rr.RecordingStream, record: RunTrace, kinematics: ArmKinematics, model_path: Path, recording_name: str,
    complete: bool,
) -> None:
    """Recording name, the ``ftcontrol`` properties and the world's axes (the blueprint: ``send_view``)."""
    names = tuple(record.joint_names)
    T = np.asarray(record.t).size
    rec.send_recording_name(recording_name)
    rec.send_property(
        "ftcontrol",
        rr.AnyValues(
            model_path=str(model_path),
            site=kinematics.site_name,
            task=str(kinematics.task),
            joints=",".join(names),
            control_steps=T,
            complete=bool(complete),
        ),
    )
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

def _send_paths_and_points(
    rec: rr.RecordingStream, record: RunTrace, t: FloatArray, target_path_points: np.ndarray | None, marker_radius: float
) -> None:
    """The static target path, the end-effector and target points over time, and the trace."""
    target_pos = np.asarray(record.target_pos, dtype=np.float64)
    path_pts = target_pos if target_path_points is None else np.asarray(target_path_points, dtype=np.float64)
    path_pts = path_pts.reshape(-1, 3)
    path_pts = path_pts[np.all(np.isfinite(path_pts), axis=1)]
    if path_pts.shape[0] >= 2:
        rec.log(
            "world/target_path",
            rr.LineStrips3D([path_pts], colors=[_TARGET_PATH_COLOR], radii=rr.Radius.ui_points(1.5)),
            static=True,
        )
    elif path_pts.shape[0] == 1:
        rec.log(
            "world/target_path", rr.Points3D(path_pts, colors=[_TARGET_PATH_COLOR], radii=marker_radius), static=True
        )

    ee = np.asarray(record.ee_pos, dtype=np.float64)
    ee_rows = np.flatnonzero(np.all(np.isfinite(ee), axis=1))
    if ee_rows.size:
        rec.log("world/ee", rr.Points3D.from_fields(colors=[_EE_COLOR], radii=marker_radius), static=True)
        rec.send_columns(
            "world/ee", indexes=[time_column(t[ee_rows])], columns=rr.Points3D.columns(positions=ee[ee_rows])
        )
        _send_trace(rec, t[ee_rows], ee[ee_rows])
    tg_rows = np.flatnonzero(np.all(np.isfinite(target_pos), axis=1))
    if tg_rows.size:
        rec.log(
            "world/target", rr.Points3D.from_fields(colors=[_TARGET_COLOR], radii=marker_radius * 0.8), static=True
        )
        rec.send_columns(
            "world/target",
            indexes=[time_column(t[tg_rows])],
            columns=rr.Points3D.columns(positions=target_pos[tg_rows]),
        )


def _send_failures(
    rec: rr.RecordingStream, record: RunTrace, replay: Replay, t: FloatArray, failure_radius: float, complete: bool
) -> None:
    """A marker on each failed joint from its failure on, and the event log."""
    n, T = len(record.joint_names), t.size
    ev_times: list[float] = []
    ev_texts: list[str] = []
    ev_levels: list[str] = []
    for ev in record.failures:
        r_txt = f"{ev.r_at_failure:.2f}" if math.isfinite(ev.r_at_failure) else "n/a"
        ev_times.append(float(ev.time))
        ev_texts.append(
            f"joint {ev.joint} {ev.mode} at t={ev.time:.2f} s, angle {ev.locked_angle:.2f} rad, "
            f"r={r_txt} before failure"
        )
        ev_levels.append("WARN")
        if not math.isclose(ev.detected_time, ev.time, rel_tol=0.0, abs_tol=1e-9):
            ev_times.append(float(ev.detected_time))
            ev_texts.append(
                f"controller detected the failure of joint {ev.joint} at t={ev.detected_time:.2f} s "
                f"(delay {ev.detected_time - ev.time:.3f} s)"
            )
            ev_levels.append("WARN")
        sel = replay.rows[t[replay.rows] >= ev.time - 1e-9]
        if 0 <= ev.index < n and sel.size:
            anchor = replay.xanchor[np.searchsorted(replay.rows, sel), ev.index]
            entity = f"world/failures/{ev.joint}"
            rec.log(
                entity,
                rr.Points3D.from_fields(colors=[_FAILURE_COLOR], radii=failure_radius),
                static=True,
            )
            rec.send_columns(entity, indexes=[time_column(t[sel])], columns=rr.Points3D.columns(positions=anchor))
            # the label above the sphere, in white (readable on the red sphere and the arm)
            send_label(rec, f"{entity}/label", f"{ev.joint} {ev.mode}", t[sel], anchor, 1.6 * failure_radius)
    if not complete:
        ev_times.append(float(t[-1]) if T else 0.0)
        ev_texts.append(INCOMPLETE_MESSAGE)
        ev_levels.append("ERROR")
    if ev_times:
        order = np.argsort(np.asarray(ev_times), kind="stable")
        rec.send_columns(
            "events",
            indexes=[time_column(np.asarray(ev_times)[order])],
            columns=rr.TextLog.columns(
                text=[ev_texts[i] for i in order], level=[ev_levels[i] for i in order]
            ),
        )


def _send_series(rec: rr.RecordingStream, record: RunTrace, t: FloatArray, names: tuple[str, ...]) -> None:
    """Joint angles, the measures, the tracking errors and the slack flag."""
    T = t.size
    if T:
        q = np.asarray(record.q, dtype=np.float64)
        r = np.asarray(record.r, dtype=np.float64)
        for i, name in enumerate(names):
            _send_scalars(rec, f"joints/q/{name}", t, q[:, i], name=name, color=_joint_color(i))
            _send_scalars(rec, f"measures/r/{name}", t, r[:, i], name=f"r {name}", color=_joint_color(i))
        _send_scalars(rec, "measures/w", t, np.asarray(record.w, dtype=np.float64), name="w", color=(31, 119, 180))
        _send_scalars(
            rec, "measures/min_r", t, np.asarray(record.min_r, dtype=np.float64), name="min r", color=(214, 39, 40)
        )
        _send_scalars(
            rec,
            "tracking/position_error",
            t,
            np.asarray(record.pos_err, dtype=np.float64),
            name="position error (m)",
            color=(44, 160, 44),
        )
        ori = np.asarray(record.ori_err, dtype=np.float64)
        if np.any(np.isfinite(ori)):
            _send_scalars(
                rec, "tracking/orientation_error", t, ori, name="orientation error (rad)", color=(148, 103, 189)
            )
        _send_scalars(
            rec,
            "controller/slack",
            t,
            np.asarray(record.slack, dtype=np.float64),
            name="slack (task relaxed)",
            color=(255, 127, 14),
            step=True,
        )


def spawn_viewer(*paths: Path) -> None:
    """Open recordings in the Rerun viewer (a detached ``rerun PATH...`` process; returns at once)."""
    subprocess.Popen(
        [_rerun_executable(), *map(str, paths)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _send_trace(rec: rr.RecordingStream, times: FloatArray, pts: FloatArray) -> None:
    """The end-effector trace as a line strip growing with time, in segments.

    Segment ``k`` covers points ``[k B, (k + 1) B]``; at each of its times it holds the
    points from its start up to that time, and after its window it keeps its last (full)
    value. The data sent is ``O(T B)`` instead of ``O(T^2)`` for one strip re-sent at every
    step, with ``B ~ sqrt(T)``.
    """
    T = times.size
    if T == 0:
        return
    B = max(16, int(math.ceil(math.sqrt(T))))
    pts32 = pts.astype(np.float32)
    n_seg = max(1, int(math.ceil((T - 1) / B)))
    for k in range(n_seg):
        start = k * B
        stop = min((k + 1) * B, T - 1)
        ends = np.arange(start + (1 if k > 0 else 0), stop + 1)
        strips = [pts32[start : e + 1] for e in ends]
        entity = f"world/traced_path/seg{k:04d}"
        rec.log(
            entity, rr.LineStrips3D.from_fields(colors=[_TRACE_COLOR], radii=rr.Radius.ui_points(2.0)), static=True
        )
        rec.send_columns(entity, indexes=[time_column(times[ends])], columns=rr.LineStrips3D.columns(strips=strips))


# ---------------------------------------------------------------------------- reading back
