"""The arm in a run recording: its geometry, logged with :mod:`rerun_loader_mjcf` once per
process and model (then re-sent as ready chunks, :mod:`ftcontrol.io.rerun_cache`), and
every body's pose over time, replayed with ``mujoco.mj_kinematics``."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray
from rerun_loader_mjcf import MJCFLogger, MJCFLogPaths

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io.rerun_cache import ChunkCache, array_digest
from ftcontrol.io.rerun_replay import PoseReplay

__all__ = [
    "ARM_ROOT", "GEOMETRY_CACHE", "Replay", "arm_body_ids", "body_entities", "framing_points", "geometry_key",
    "label_style", "moving_bodies", "replay_kinematics", "send_model_geometry",
]

FloatArray = NDArray[np.float64]

ARM_ROOT = "world/arm"
"""Entity root under which :mod:`rerun_loader_mjcf` logs the model."""


class _ArmGeometryLogger(MJCFLogger):
    """:class:`rerun_loader_mjcf.MJCFLogger` that logs only the geometry.

    Body poses are sent column-wise by :func:`write_recording`, so the single initial pose
    that ``log_model`` would log is skipped; planes without a texture (which the loader
    skips with a warning) are drawn as a flat quad in the geom's colour; geom types the
    loader cannot draw (height fields, SDFs) are left out with a warning instead of failing.
    """

    def log_data(self, data: mujoco.MjData, recording: rr.RecordingStream | None = None) -> None:
        """Do nothing: body transforms are sent in bulk by :func:`write_recording`."""

    def _log_primitive_geom(
        self,
        entity_path: str,
        geom: Any,
        rgba: Any,
        recording: rr.RecordingStream | None,
    ) -> None:
        try:
            super()._log_primitive_geom(entity_path, geom, rgba, recording)
        except NotImplementedError as exc:  # e.g. height fields: leave the geom out
            warnings.warn(f"recording: geom not drawn: {exc}", stacklevel=2)

    def _log_plane_geom(
        self,
        entity_path: str,
        geom: Any,
        mat_id: int,
        tex_id: int,
        recording: rr.RecordingStream,
    ) -> None:
        if tex_id != -1:
            super()._log_plane_geom(entity_path, geom, mat_id, tex_id, recording)
            return
        extent = max(float(self.model.stat.extent), 1.0)
        hx = float(geom.size[0]) if geom.size[0] > 0 else extent
        hy = float(geom.size[1]) if geom.size[1] > 0 else extent
        rgba = self.model.mat_rgba[mat_id] if mat_id != -1 else geom.rgba
        color = (np.asarray(rgba, dtype=np.float64) * 255).astype(np.uint8)
        rr.log(
            entity_path,
            rr.Mesh3D(
                vertex_positions=[[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]],
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                vertex_normals=[[0.0, 0.0, 1.0]] * 4,
                vertex_colors=np.tile(color, (4, 1)),
            ),
            static=True,
            recording=recording,
        )


@dataclass(frozen=True)
class Replay:
    """Body poses and arm joint anchors at the rows of a run where ``q`` is finite."""

    rows: NDArray[np.int64]  # indices into record.t
    xpos: FloatArray  # (k, nbody, 3)
    xquat_xyzw: FloatArray  # (k, nbody, 4)
    xanchor: FloatArray  # (k, n, 3)


def replay_kinematics(model: mujoco.MjModel, kinematics: ArmKinematics, q: FloatArray,
                      replay: PoseReplay | None = None) -> Replay:
    """Forward kinematics of every finite row of ``q`` (other coordinates at ``qpos0``), with
    ``replay`` (:class:`~ftcontrol.io.rerun_replay.PoseReplay` of the model and arm; a new one
    if None)."""
    rows = np.flatnonzero(np.all(np.isfinite(q), axis=1)).astype(np.int64)
    replay = PoseReplay(model, kinematics.qpos_ids) if replay is None else replay
    xpos, xquat, xanchor = replay(q, rows)
    return Replay(rows, xpos, xquat[:, :, [1, 2, 3, 0]], xanchor[:, np.asarray(kinematics.joint_ids)])


def arm_body_ids(model: mujoco.MjModel, kinematics: ArmKinematics) -> list[int]:
    """The bodies the arm's joints move (every body below one of them) and the base they
    hang from (the parent of the first joint's body, unless it is the world)."""
    jb = {int(model.jnt_bodyid[j]) for j in kinematics.joint_ids}
    out = []
    for b in range(1, model.nbody):
        a = b
        while a != 0 and a not in jb:
            a = int(model.body_parentid[a])
        if a != 0:
            out.append(b)
    base = int(model.body_parentid[min(jb)]) if jb else 0
    return sorted(set(out) | ({base} if base != 0 else set()))


def framing_points(model: mujoco.MjModel, kinematics: ArmKinematics, replay: Replay, *extra: FloatArray,
                   samples: int = 50, body_ids: list[int] | None = None) -> FloatArray:
    """``(N, 3)`` points the 3D view must show: the arm's body origins and joint anchors at up
    to ``samples`` rows of the run (evenly spaced), the base, and ``extra`` points (the
    target path, the end-effector trace); ``body_ids``: :func:`arm_body_ids` if known."""
    ids = arm_body_ids(model, kinematics) if body_ids is None else body_ids
    k = replay.rows.size
    sel = np.unique(np.linspace(0, k - 1, min(samples, k)).round().astype(int)) if k else np.empty(0, dtype=int)
    pts = [replay.xpos[sel][:, ids].reshape(-1, 3), replay.xanchor[sel].reshape(-1, 3)]
    pts += [np.asarray(e, dtype=np.float64).reshape(-1, 3) for e in extra]
    return np.concatenate(pts, axis=0) if pts else np.empty((0, 3))


def _body_name(model: mujoco.MjModel, body_id: int) -> str:
    # Same naming as rerun_loader_mjcf (name, else body_<id>).
    name = model.body(body_id).name
    return name if name else f"body_{body_id}"


def label_style(text: str) -> Any:
    """The style of a text label (a white label on a point too small to see, readable
    whatever colour it sits on); its positions are sent over time."""
    return rr.Points3D.from_fields(colors=[(255, 255, 255)], radii=rr.Radius.ui_points(1.0), labels=[text],
                                   show_labels=True)


GEOMETRY_CACHE = ChunkCache(size=4)
"""The geometry chunks of the last models logged in this process, by :func:`geometry_key`."""

# Everything of a model that rerun_loader_mjcf (and _ArmGeometryLogger) reads to draw it.
_GEOMETRY_FIELDS = (
    "names", "name_bodyadr", "name_geomadr", "geom_type", "geom_bodyid", "geom_contype", "geom_conaffinity",
    "geom_group", "geom_pos", "geom_quat", "geom_size", "geom_rgba", "geom_matid", "geom_dataid", "mat_texid",
    "mat_rgba", "mat_texrepeat", "mat_texuniform", "tex_pathadr", "tex_adr", "tex_height", "tex_width",
    "tex_nchannel", "tex_data", "mesh_vertadr", "mesh_vertnum", "mesh_faceadr", "mesh_facenum", "mesh_normaladr",
    "mesh_texcoordadr", "mesh_vert", "mesh_normal", "mesh_face", "mesh_facenormal", "mesh_texcoord",
    "mesh_facetexcoord",
)


def geometry_key(model: mujoco.MjModel) -> bytes:
    """Identifies the geometry :func:`send_model_geometry` logs for ``model``: a digest of
    every model array the loader reads (so an edited model is logged afresh)."""
    return array_digest([*(getattr(model, f) for f in _GEOMETRY_FIELDS), float(model.stat.extent)])


def send_model_geometry(rec: rr.RecordingStream, model: mujoco.MjModel) -> list[str]:
    """The arm's geometry (static); returns each body's entity path (index = body id), for
    streaming the poses with :func:`moving_bodies`.

    The geometry of a model is logged once per process (:data:`GEOMETRY_CACHE`), as one
    static chunk per geom (the loader logs the primitives' shapes at the current time; they
    do not change, and static they show at every time); later recordings of the same model
    get the same chunks, re-sent in one call."""

    def log(stream: rr.RecordingStream) -> None:
        _ArmGeometryLogger(model, entity_path_prefix=ARM_ROOT).log_model(recording=stream)

    rr.send_chunks(GEOMETRY_CACHE.get(geometry_key(model), log, static=True), recording=rec)
    return body_entities(model)


def body_entities(model: mujoco.MjModel) -> list[str]:
    """Entity path of every body (index = body id), as :mod:`rerun_loader_mjcf` names them."""
    paths = MJCFLogPaths(ARM_ROOT)
    return [paths.body_path(_body_name(model, b)) for b in range(model.nbody)]


def moving_bodies(model: mujoco.MjModel, kinematics: ArmKinematics) -> NDArray[np.bool_]:
    """``(nbody,)`` True for the bodies an arm joint moves (an arm joint on the body or on
    one of its ancestors)."""
    arm_bodies = {int(model.jnt_bodyid[j]) for j in kinematics.joint_ids}
    moving = np.zeros(model.nbody, dtype=bool)
    for b in range(1, model.nbody):  # parents come before children in MuJoCo's body order
        moving[b] = b in arm_bodies or bool(moving[int(model.body_parentid[b])])
    return moving
