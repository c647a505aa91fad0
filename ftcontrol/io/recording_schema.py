"""What a run recording holds: its application id, timeline and entities (no Rerun here).

The writer is :mod:`ftcontrol.io.recording`, the layout :mod:`ftcontrol.io.blueprint`, the
reader :mod:`ftcontrol.io.rerun_read`.
"""

from __future__ import annotations

__all__ = ["APPLICATION_ID", "ARM_ROOT", "ENTITY_PATHS", "INCOMPLETE_MESSAGE", "PROPERTY", "TIMELINE"]

APPLICATION_ID = "ftcontrol"
"""Rerun application id of every recording."""

TIMELINE = "sim_time"
"""Name of the (duration) timeline holding simulated time in seconds."""

INCOMPLETE_MESSAGE = "run interrupted: recording incomplete"
"""Text of the ERROR entry written at the last time of an incomplete run."""

PROPERTY = "ftcontrol"
"""The recording property (``/__properties/ftcontrol``) holding ``model_path``, ``site``,
``task``, ``joints`` (comma-separated), ``control_steps`` and ``complete``."""

ARM_ROOT = "world/arm"
"""Entity root of the arm: ``bodies/<body>`` (poses) and ``visual_geometries/<body>/<geom>``."""

ENTITY_PATHS: dict[str, str] = {
    "world": "3D space of the scene, world frame of the MuJoCo model (right-handed, Z up, metres); static view coordinates.",
    f"{ARM_ROOT}/visual_geometries/<body>/<geom>": (
        "static geometry of each visual geom of the model (Mesh3D for meshes and planes; "
        "Boxes3D / Capsules3D / Cylinders3D / Ellipsoids3D for the other primitives), attached to its body's "
        "frame (CoordinateFrame) at the geom's pose (InstancePoses3D)"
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
    "marks/<plot>/<joint>_locked": (
        "SeriesLines over sim_time: a vertical line (two values at the failure time spanning the plot's data) "
        "on each time-series plot (r, w, tracking, slack, q) at each failure"
    ),
    "marks/<plot>/<joint>_detected": "the same at the failure's detection, when it is later than the failure",
    "risk/fatal": (
        "`ftcontrol risk` only: Scalars over sim_time, one series per arm joint (legend '<joint> fatal', joint "
        "order): at each failure instant t_k where a lock of joint a (0-based) is fatal the value a + 1 (its "
        "row), else NaN (SeriesPoints: red squares)"
    ),
    "risk/survivable": "`ftcontrol risk` only: the same where the lock is survivable (green dots)",
    "risk/map": "`ftcontrol risk` only: static EncodedImage, the risk_map.png",
}
"""Every entity path of a run recording, with what it holds."""
