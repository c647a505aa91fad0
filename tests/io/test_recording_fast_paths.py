"""The recording's fast paths give the same data as the SDK's own calls and MuJoCo:

* :mod:`ftcontrol.io.rerun_columns` builds the Arrow arrays ``rr.Scalars.columns``,
  ``rr.Points3D.columns``, ``rr.Transform3D.columns``, ``rr.LineStrips3D.columns`` and
  ``rr.TimeColumn`` build (same types and values), in memory of their own, and its sender
  writes what ``RecordingStream.send_columns`` writes;
* :class:`~ftcontrol.io.rerun_replay.PoseReplay` gives ``mujoco.mj_kinematics``'s poses;
* the geometry cache re-sends the same geometry to a second recording of the model, and
  logs an edited model afresh;
* the blueprint is sent once and re-framed in place (and still whole through the public
  call when the SDK's internals are not there);
* rows with non-finite values are left out of the points, the trace and the body poses.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.io import rerun_arm, rerun_cache, rerun_columns as cols, rerun_view
from ftcontrol.io.blueprint import TIMELINE, Framing, make_blueprint
from ftcontrol.io.rerun_log import write_recording
from ftcontrol.io.rerun_replay import PoseReplay, replay_poses_mujoco
from ftcontrol.io.rerun_trace import TRACE_ENTITY
from conftest import MODELS
from test_recording import blueprint_cameras, chunks_by_entity, column_rows, planar_model, stream_record, synthetic_record

RNG = np.random.default_rng(7)


def _flat(a: pa.Array) -> tuple[list[list[int]], np.ndarray]:
    """The list lengths at every nesting level and the leaf values of a (list) array."""
    lengths = []
    while pa.types.is_list(a.type) or pa.types.is_fixed_size_list(a.type):
        if pa.types.is_list(a.type):
            lengths.append(a.value_lengths().to_pylist())
        a = a.flatten()
    return lengths, a.to_numpy(zero_copy_only=False)


def _same_columns(ours: cols.Components, sdk: object) -> None:
    """``ours`` holds the SDK's columns: same descriptors, Arrow types, lengths and values (NaN too)."""
    theirs = {c.component_descriptor().component: c for c in sdk}  # type: ignore[attr-defined]
    assert sorted(d.component for d in ours) == sorted(theirs)
    for desc, arr in ours.items():
        ref = theirs[desc.component]
        assert (desc.archetype, desc.component_type) == (ref.component_descriptor().archetype,
                                                          ref.component_descriptor().component_type)
        expected = ref.as_arrow_array()
        assert arr.type == expected.type, desc.component
        (la, va), (lb, vb) = _flat(arr), _flat(expected)
        assert la == lb and va.dtype == vb.dtype, desc.component
        np.testing.assert_array_equal(va, vb)


def test_columns_equal_the_sdk_builders() -> None:
    q = RNG.normal(size=(40, 7))
    q[5, 2] = np.nan
    _same_columns(cols.scalars(q[:, 0]), rr.Scalars.columns(scalars=q[:, 0]))
    _same_columns(cols.scalars(q), rr.Scalars.columns(scalars=q).partition([7] * 40))
    blocks = [q, q[:, 3], q[:, :2], q[:, 6].astype(bool)]
    for ours, block in zip(cols.many_scalars(blocks), blocks):
        b = np.asarray(block, dtype=float)
        _same_columns(ours, rr.Scalars.columns(scalars=b) if b.ndim == 1 else
                      rr.Scalars.columns(scalars=b).partition([b.shape[1]] * b.shape[0]))
    _same_columns(cols.points3d(q[:, :3]), rr.Points3D.columns(positions=q[:, :3]))
    _same_columns(cols.transforms3d(q[:, :3], q[:, 3:]), rr.Transform3D.columns(translation=q[:, :3], quaternion=q[:, 3:]))
    many = RNG.normal(size=(3, 40, 7))
    for i, ours in enumerate(cols.many_transforms3d(many[:, :, :3], many[:, :, 3:])):
        _same_columns(ours, rr.Transform3D.columns(translation=many[i, :, :3], quaternion=many[i, :, 3:]))
    pts = q[:9, :3]
    strips = [pts[:2], pts[2:7], pts[7:7], pts[7:]]
    _same_columns(cols.strips3d(pts, [2, 5, 0, 2]), rr.LineStrips3D.columns(strips=strips))
    texts, levels = ["joint j3 locked", "détecté", ""], ["WARN", "ERROR", "WARN"]
    ours_log = cols.text_log(texts, levels)
    for ref in rr.TextLog.columns(text=texts, level=levels):
        arr = ours_log[ref.component_descriptor()]
        assert arr.type == ref.as_arrow_array().type and arr.to_pylist() == ref.as_arrow_array().to_pylist()
    assert len(ours_log) == 2
    t = np.arange(40) * 0.01 + 0.37
    assert cols.TimeIndex(TIMELINE, t).as_arrow_array().equals(rr.TimeColumn(TIMELINE, duration=t).as_arrow_array())


def test_columns_own_their_memory() -> None:
    """Editing the numpy source after building leaves the columns unchanged (they are copies
    Arrow owns, released without the GIL when Rerun's writer drops them)."""
    q = RNG.normal(size=(10, 7))
    t = np.arange(10) * 0.1
    built = [cols.scalars(q), cols.points3d(q[:, :3]), cols.transforms3d(q[:, :3], q[:, 3:]), cols.strips3d(q[:, :3], [10])]
    index = cols.TimeIndex(TIMELINE, t)
    before = [[a.to_pylist() for a in c.values()] for c in built], index.array.to_pylist()
    q[:] = 0.0
    t[:] = 0.0
    assert ([[a.to_pylist() for a in c.values()] for c in built], index.array.to_pylist()) == before


def test_sender_and_static_logger_write_what_the_sdk_writes(tmp_path: Path) -> None:
    q = RNG.normal(size=(30, 7))
    t = np.arange(30) * 0.01
    files = {}
    for how in ("sdk", "fast"):
        rec = rr.RecordingStream("ftcontrol-test")
        rec.set_sinks(rr.FileSink(str(tmp_path / f"{how}.rrd")))
        style = rr.SeriesLines(names=[f"j{i}" for i in range(7)], colors=[(10 * i, 0, 0) for i in range(7)], widths=[1.5] * 7)
        if how == "sdk":
            rec.log("a/q", style, static=True)
            rec.send_columns("a/q", indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=rr.Scalars.columns(scalars=q).partition([7] * 30))
            rec.send_columns("a/tf", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                             columns=rr.Transform3D.columns(translation=q[:, :3], quaternion=q[:, 3:]))
        else:
            send = cols.sender(rec)
            cols.static_logger(rec)("a/q", cols.static_batches(("test-style",), lambda: style))
            send("a/q", cols.TimeIndex(TIMELINE, t), cols.scalars(q))
            send("a/tf", cols.TimeIndex(TIMELINE, t), cols.transforms3d(q[:, :3], q[:, 3:]))
        rec.flush()
        rec.disconnect()
        files[how] = {(c.entity_path, c.is_static): c.to_record_batch() for c in RrdReader(tmp_path / f"{how}.rrd").stream()
                      if c.entity_path.startswith("/a/")}
    assert files["sdk"].keys() == files["fast"].keys() == {("/a/q", True), ("/a/q", False), ("/a/tf", False)}
    for entity, batch in files["sdk"].items():
        mine = files["fast"][entity]
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        assert sorted(names) == sorted(n for n in mine.schema.names if n != "rerun.controls.RowId")
        for n in names:
            assert mine.column(n).to_pylist() == batch.column(n).to_pylist(), (entity, n)


def test_static_batches_and_properties_write_what_the_sdk_writes(tmp_path: Path) -> None:
    """One-row columns logged statically (:func:`batches_of`), the recording property of
    :func:`any_values` and a style's cached static chunk (:func:`static_chunk`) are what
    ``rr.log(..., static=True)`` and ``send_property`` write."""
    pts = RNG.normal(size=(12, 3))
    style = rr.SeriesLines(names=["a", "b"], colors=[(1, 2, 3), (4, 5, 6)], widths=[1.5, 2.0],
                           interpolation_mode=rr.components.InterpolationMode.StepAfter)
    props = {"model_path": "m.xml", "control_steps": 850, "complete": True, "gain": 0.25}
    files = {}
    for how in ("sdk", "fast"):
        rec = rr.RecordingStream("ftcontrol-test")
        rec.set_sinks(rr.FileSink(str(tmp_path / f"{how}.rrd")))
        if how == "sdk":
            rec.log("a/tf", rr.Transform3D(translation=pts[0], quaternion=[0.0, 0.6, 0.0, 0.8]), static=True)
            rec.log("a/path", rr.LineStrips3D([pts], colors=[(1, 2, 3)]), static=True)
            rec.log("a/p", rr.Points3D(pts[:1]), static=True)
            rec.send_property("ftcontrol", rr.AnyValues(**props))
            rec.log("a/style", style, static=True)
        else:
            log = cols.static_logger(rec)
            log("a/tf", cols.batches_of(cols.transforms3d(pts[:1], [[0.0, 0.6, 0.0, 0.8]])))
            log("a/path", [*cols.batches_of(cols.strips3d(pts, [12])),
                           *cols.static_batches(("test-path",), lambda: rr.LineStrips3D.from_fields(colors=[(1, 2, 3)]))])
            log("a/p", cols.batches_of(cols.points3d(pts[:1])))
            log("/__properties/ftcontrol", cols.any_values(**props))
            chunk = rerun_cache.static_chunk("a/style", ("test-style-chunk",), lambda: list(style.as_component_batches()))
            rr.send_chunks([chunk], recording=rec)
        rec.flush()
        rec.disconnect()
        files[how] = {(c.entity_path, c.is_static): c.to_record_batch() for c in RrdReader(tmp_path / f"{how}.rrd").stream()
                      if c.entity_path.startswith(("/a/", "/__properties/"))}
    assert files["sdk"].keys() == files["fast"].keys() == {
        (e, True) for e in ("/a/tf", "/a/path", "/a/p", "/a/style", "/__properties/ftcontrol")}
    for entity, batch in files["sdk"].items():
        mine = files["fast"][entity]
        names = sorted(n for n in batch.schema.names if n != "rerun.controls.RowId")
        assert names == sorted(n for n in mine.schema.names if n != "rerun.controls.RowId"), entity
        for n in names:
            assert mine.column(n).to_pylist() == batch.column(n).to_pylist(), (entity, n)
            assert mine.schema.field(n).metadata == batch.schema.field(n).metadata, (entity, n)
    with pytest.raises(TypeError, match="bool, int, float, str"):
        cols.any_values(bad=[1])


FREE_BALL_XML = """
<mujoco><worldbody>
 <body name="a" pos="0.1 0 0.2" quat="0.9 0.1 0.2 0.3"><freejoint/><geom size="0.1"/>
  <body name="b" pos="0 0.3 0"><joint type="ball" pos="0.05 0 0"/><geom size="0.1"/>
   <body name="c" pos="0.2 0 0" quat="1 1 0 0"><joint type="slide" axis="0 1 1"/>
    <joint type="hinge" axis="1 0 0" pos="0 0.1 0"/><geom size="0.1"/></body></body></body>
 <body name="m" mocap="true" pos="1 2 3" quat="0.5 0.5 0.5 0.5"><geom size="0.1"/>
  <body name="mc" pos="0 0 1"><joint type="hinge" axis="0 1 0"/><geom size="0.1"/></body></body>
 <body name="d" pos="0 0 1"><joint type="hinge" axis="0 0 1" ref="0.3"/><geom size="0.1"/></body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("model_name", ["planar3r.xml", "kuka_iiwa14.xml", "franka_panda.xml", "free-ball-slide-mocap"])
def test_pose_replay_equals_mj_kinematics(model_name: str) -> None:
    if model_name.endswith(".xml"):
        model = mujoco.MjModel.from_xml_path(str(MODELS / model_name))
        ids = np.array([model.jnt_qposadr[j] for j in range(model.njnt) if model.jnt_type[j] in (2, 3)])
    else:
        model = mujoco.MjModel.from_xml_string(FREE_BALL_XML)
        ids = np.arange(model.nq)  # every coordinate, free and ball quaternions included
    q = RNG.normal(size=(25, ids.size))
    rows = np.array([0, 3, 4, 10, 24])
    fast = PoseReplay(model, ids)(q, rows)
    data = mujoco.MjData(model)
    for out, row in enumerate(rows):
        data.qpos[:] = model.qpos0
        data.qpos[ids] = q[row]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(fast[0][out], data.xpos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast[1][out], data.xquat, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast[2][out], data.xanchor, rtol=0, atol=1e-12)
    for a, b in zip(fast, replay_poses_mujoco(model, ids, q, rows)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    slow = PoseReplay(model, ids)
    slow.fast, slow.data = False, mujoco.MjData(model)  # the path without numba
    for a, b in zip(fast, slow(q, rows)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def _geometry(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for e, chunks in chunks_by_entity(path).items():
        if e.startswith("world/arm/visual_geometries/"):
            out[e] = sorted(str(c.to_record_batch().drop_columns(["rerun.controls.RowId"]).to_pylist()) for c in chunks)
    return out


def test_geometry_cache_reuses_and_refreshes(tmp_path: Path) -> None:
    model, mpath = planar_model(tmp_path)
    kin = ArmKinematics(model, site="ee", task="planar-xy")
    rec = synthetic_record(kin, steps=40)
    rerun_arm.GEOMETRY_CACHE.clear()
    kw = dict(model=model, model_path=mpath, kinematics=kin, record=rec, recording_name="g")
    first = write_recording(tmp_path / "a.rrd", **kw)
    assert len(rerun_arm.GEOMETRY_CACHE) == 1
    second = write_recording(tmp_path / "b.rrd", **kw)
    assert len(rerun_arm.GEOMETRY_CACHE) == 1  # the same chunks again
    geometry = _geometry(first)
    assert geometry and geometry == _geometry(second)
    # one static chunk per geom entity, with everything the loader logged for it
    geoms = {e: c for e, c in chunks_by_entity(first).items() if e.startswith("world/arm/visual_geometries/")}
    assert all(len(c) == 1 and c[0].is_static for c in geoms.values())
    names = {n.split(":")[0] for c in geoms.values() for n in c[0].to_record_batch().schema.names}
    assert {"CoordinateFrame", "InstancePoses3D", "Capsules3D", "Mesh3D"} <= names
    edited = mujoco.MjModel.from_xml_path(str(mpath))
    edited.geom_rgba[1] = [0.0, 1.0, 0.0, 1.0]
    assert rerun_arm.geometry_key(edited) != rerun_arm.geometry_key(model)
    third = write_recording(tmp_path / "c.rrd", **{**kw, "model": edited})
    assert len(rerun_arm.GEOMETRY_CACHE) == 2 and _geometry(third) != geometry


def _layout_views(item: object) -> set[tuple[str, str]]:
    """``(name, class)`` of every view of a blueprint object."""
    if hasattr(item, "class_identifier"):
        return {(item.name, item.class_identifier)}  # type: ignore[attr-defined]
    out: set[tuple[str, str]] = set()
    for child in getattr(getattr(item, "root_container", item), "contents", None) or ():
        out |= _layout_views(child)
    return out


def test_blueprint_sent_once_and_reframed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model, mpath = planar_model(tmp_path)
    kin = ArmKinematics(model, site="ee", task="planar-xy")
    rec = synthetic_record(kin, steps=60)
    out = tmp_path / "bp.rrd"
    send = rerun_view.BlueprintSender(rr.RecordingStream("ftcontrol"), "ftcontrol", has_orientation=False)
    send.rec.set_sinks(rr.FileSink(str(out)))
    send.send(Framing((1.0, 2.0, 3.0), (0.0, 0.0, 0.0)))
    send.reframe(None)  # keeps the camera
    send.reframe(Framing((1.0, 2.0, 3.0), (0.0, 0.0, 0.0)))  # the same camera: nothing sent
    send.reframe(Framing((4.0, 5.0, 6.0), (0.0, 0.0, 0.0)))
    send.close()
    send.rec.flush()
    send.rec.disconnect()
    assert [p for p, _ in blueprint_cameras(out)] == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    # the layout is make_blueprint's: its views, by name and kind
    names = set()
    for c in RrdReader(out).stream(store=RrdReader(out).blueprints()[0]):
        b = c.to_record_batch()
        if c.entity_path.count("/") == 2 and c.entity_path.startswith("/view/") and "ViewBlueprint:display_name" in b.schema.names:
            names.add((b.column("ViewBlueprint:display_name").to_pylist()[0][0], b.column("ViewBlueprint:class_identifier").to_pylist()[0][0]))
    assert names == _layout_views(make_blueprint(has_orientation=False))
    # without the SDK's blueprint internals: a whole blueprint each time, through the public call
    monkeypatch.setattr(rerun_view, "layout_chunks", lambda *a: (_ for _ in ()).throw(AttributeError("no")))
    write_recording(tmp_path / "fallback.rrd", model=model, model_path=mpath, kinematics=kin, record=rec,
                    recording_name="f")
    assert RrdReader(tmp_path / "fallback.rrd").blueprints()


def test_non_finite_rows_are_left_out(tmp_path: Path) -> None:
    model, mpath = planar_model(tmp_path)
    kin = ArmKinematics(model, site="ee", task="planar-xy")
    rec = synthetic_record(kin, steps=60)
    rec.ee_pos[[7, 8, 31]] = np.nan
    rec.target_pos[12] = np.nan
    rec.q[20] = np.nan
    out = write_recording(tmp_path / "nan.rrd", model=model, model_path=mpath, kinematics=kin, record=rec,
                          recording_name="nan")
    chunks = chunks_by_entity(out)
    for entity, arr in (("world/ee", rec.ee_pos), ("world/target", rec.target_pos)):
        times, rows = column_rows(chunks[entity], "Points3D:positions")
        ok = np.all(np.isfinite(arr), axis=1)
        np.testing.assert_allclose(times, rec.t[ok], atol=1e-9)
        np.testing.assert_allclose(np.asarray([r[0] for r in rows]), arr[ok], atol=1e-6)
    body = f"world/arm/bodies/{model.body(int(model.jnt_bodyid[kin.joint_ids[-1]])).name}"
    times, _ = column_rows(chunks[body], "Transform3D:translation")
    np.testing.assert_allclose(times, np.delete(rec.t, 20), atol=1e-9)
    strips = [np.asarray(r[0], dtype=float) for r in column_rows(chunks[TRACE_ENTITY], "LineStrips3D:strips")[1]]
    assert all(np.all(np.isfinite(s)) for s in strips)
    joined = np.concatenate([strips[0]] + [s[1:] if s.size and np.allclose(s[0], p[-1]) else s
                                            for p, s in zip(strips, strips[1:])])
    np.testing.assert_allclose(joined, rec.ee_pos[np.all(np.isfinite(rec.ee_pos), axis=1)], atol=1e-6)


def test_streamed_recording_holds_the_trace(tmp_path: Path) -> None:
    """A run streamed in chunks: every series, point and body pose read back equals the trace,
    the end-effector trace's segments join into the whole path, and the failure marks stand
    at the failure and detection times across each plot's data."""
    model, mpath = planar_model(tmp_path)
    kin = ArmKinematics(model, site="ee", task="planar-xy")
    rec = synthetic_record(kin, steps=450)
    out = stream_record(tmp_path / "s.rrd", model, mpath, kin, rec, chunk=100, path_points=rec.target_pos[::5])
    from ftcontrol.io.rerun_read import read_series

    for entity, expected in (("joints/q", rec.q), ("measures/r", rec.r), ("measures/w", rec.w),
                             ("measures/min_r", rec.min_r), ("tracking/position_error", rec.pos_err),
                             ("controller/slack", rec.slack.astype(float))):
        t, v = read_series(out, entity)
        np.testing.assert_allclose(t, rec.t, atol=1e-9)
        np.testing.assert_allclose(v, expected, rtol=0, atol=1e-12, equal_nan=True)
    chunks = chunks_by_entity(out)
    for entity, expected in (("world/ee", rec.ee_pos), ("world/target", rec.target_pos)):
        _, rows = column_rows(chunks[entity], "Points3D:positions")
        np.testing.assert_allclose(np.asarray([r[0] for r in rows]), expected, atol=1e-6)
    data = mujoco.MjData(model)
    for b in range(1, model.nbody):
        times, rows = column_rows(chunks[f"world/arm/bodies/{model.body(b).name}"], "Transform3D:translation")
        assert len(rows) == rec.t.size
        for k in (0, 99, 100, 449):
            data.qpos[kin.qpos_ids] = rec.q[k]
            mujoco.mj_kinematics(model, data)
            np.testing.assert_allclose(np.asarray(rows[k]).reshape(3), data.xpos[b], atol=1e-6)
    assert not any(e.startswith(f"{TRACE_ENTITY}/") for e in chunks)  # one entity
    times, rows = column_rows(chunks[TRACE_ENTITY], "LineStrips3D:strips")
    strips = [np.asarray(r[0]) for r in rows]
    np.testing.assert_allclose(np.concatenate([strips[0]] + [s[1:] for s in strips[1:]]), rec.ee_pos, atol=1e-6)
    ends = np.searchsorted(np.round(rec.t, 9), np.round(times, 9))
    assert {99, 199, 299, 399, 449} <= set(ends.tolist())  # every chunk's last row, the strips joining across chunks
    ev = rec.failures[0]
    for plot, arrays in (("w", (rec.w, rec.min_r)), ("q", (rec.q,)), ("r", None)):
        for what, tm in (("locked", ev.time), ("detected", ev.detected_time)):
            t, v = read_series(out, f"marks/{plot}/{ev.joint}_{what}")
            np.testing.assert_allclose(t, [tm, tm], atol=1e-9)
            if arrays is None:
                assert list(v) == [0.0, 1.0]
            else:
                vals = np.concatenate([np.ravel(a) for a in arrays])
                assert v[0] <= np.nanmin(vals) and v[1] >= np.nanmax(vals)
