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
  tracking errors and the controller's slack flag), one entity per quantity (the per-joint
  ones hold one series per joint, named by joint), each chunk sent with one ``send_columns``;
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

import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io.blueprint import MARK_ENTITY_PATHS, TIMELINE, make_blueprint
from ftcontrol.io.rerun_arm import ARM_ROOT
from ftcontrol.io.rerun_stream import APPLICATION_ID, INCOMPLETE_MESSAGE, RecordingStreamer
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
    "world/traced_path": (
        "LineStrips3D over sim_time: the end-effector trace, one short strip every few control steps (the "
        "points since the one before), which the 3D view draws from the run's start up to the time cursor (a "
        "visible time range on this entity in the blueprint), so the trace grows with the time cursor "
        "without re-sending the whole path at every step"
    ),
    "world/ee": "Points3D over sim_time: the end-effector site position (record.ee_pos)",
    "world/target": "Points3D over sim_time: the target position (record.target_pos)",
    "world/failures/<joint>": (
        "Points3D over sim_time: a red sphere at the anchor (xanchor) of each failed joint, from the time its "
        "brake engaged on"
    ),
    "joints/q": (
        "Scalars over sim_time, one series per arm joint (legend: the joint's name, in joint order): "
        "measured joint angles (rad)"
    ),
    "measures/r": (
        "Scalars over sim_time, one series per arm joint (legend 'r <joint>', in joint order): relative "
        "manipulability r_i of each joint over the joints the controller believes work (NaN once the joint is "
        "known to be locked)"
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
    """Write one run as a Rerun recording file (one chunk of :class:`RecordingStreamer`).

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
    t = np.asarray(record.t, dtype=np.float64).reshape(-1)
    T = t.size
    names = tuple(record.joint_names)
    n = len(names)
    if np.asarray(record.q).shape != (T, n):
        raise ValueError(f"record.q has shape {np.shape(record.q)}, expected ({T}, {n}) (trim the record first)")
    if tuple(kinematics.joint_names) != names:
        raise ValueError(f"record joints {names} do not match the arm's joints {kinematics.joint_names}")
    streamer = RecordingStreamer(
        path, model=model, model_path=model_path, kinematics=kinematics, recording_name=recording_name,
        target_path_points=target_path_points, expected_steps=T, geometry=geometry,
    )
    try:
        streamer.send(record, 0, T, record.failures, flush=False)  # finish flushes
    except BaseException:
        streamer.close()
        raise
    streamer.finish(complete=complete, steps=T)
    if spawn:
        spawn_viewer(path)
    return path


def spawn_viewer(*paths: Path) -> None:
    """Open recordings in the Rerun viewer (a detached ``rerun PATH...`` process; returns at once)."""
    subprocess.Popen(
        [_rerun_executable(), *map(str, paths)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


