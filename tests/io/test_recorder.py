"""Tests of :mod:`ftcontrol.io.recorder`: a run recorded by the helper process is the same
recording as one made in-process (every entity's data, read back with the Rerun SDK); the
helper is started once and reused; its failures are one-line write errors; it completes the
recording of a process that died; signals to the simulating process do not reach it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from conftest import ROOT, write_planar3r_scenario
from ftcontrol.errors import InputError
from ftcontrol.experiments.runner import PARTIAL_RRD_NAME, run_scenario
from ftcontrol.io import recorder as helper
from ftcontrol.io.rerun_flush import RecordingWriteError
from ftcontrol.io.rerun_read import read_series, read_text_log
from ftcontrol.io.rerun_stream import INCOMPLETE_MESSAGE
from ftcontrol.io.rerun_trace import TRACE_ENTITY
from ftcontrol.sim.scenario import default_scenario_path, load_scenario

pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")

TRACE = TRACE_ENTITY
"""The end-effector trace (its strips end at each chunk's last row: compared as points)."""


def _nan_free(v: object) -> object:
    """``v`` with every NaN as the string ``"nan"`` (so that equal data compares equal)."""
    if isinstance(v, list):
        return [_nan_free(x) for x in v]
    return "nan" if isinstance(v, float) and v != v else v


def _values(column: pa.Array) -> list:
    return _nan_free((column.cast(pa.int64()) if pa.types.is_duration(column.type) else column).to_pylist())


def _entities(path: Path) -> dict[str, dict[str, list]]:
    """Per entity of the recording store (no blueprint): per component, the static value or
    the values of every row in time order (times included, as ``"time"``)."""
    rows: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream():
        entity = chunk.entity_path.lstrip("/")
        batch = chunk.to_record_batch()
        data = {n: _values(batch.column(n)) for n in batch.schema.names if not n.startswith("rerun.controls")}
        key = "static" if chunk.is_static else "temporal"
        rows.setdefault(entity, {}).setdefault(key, []).append(data)
    out: dict[str, dict[str, list]] = {}
    for entity, kinds in rows.items():
        merged: dict[str, list] = {}
        for data in kinds.get("static", []):
            merged.update({f"static {n}": v for n, v in data.items()})
        temporal = kinds.get("temporal", [])
        if temporal:
            names = sorted({n for d in temporal for n in d})
            table = [tuple(d.get(n, [None] * len(next(iter(d.values()))))[i] for n in names)
                     for d in temporal for i in range(len(next(iter(d.values()))))]
            table.sort(key=lambda r: r[names.index("sim_time")])
            merged.update({n: [r[j] for r in table] for j, n in enumerate(names)})
        out[entity] = merged
    return out


def _trace_points(ents: dict[str, dict[str, list]]) -> np.ndarray:
    """Every point of the end-effector trace's strips, unique and sorted."""
    pts = [p for strips in ents[TRACE].get("LineStrips3D:strips", []) for strip in strips for p in strip]
    return np.unique(np.asarray(pts, dtype=np.float32).reshape(-1, 3), axis=0)


def _same_recording(a_path: Path, b_path: Path) -> None:
    """Every entity's data equal (the start time, when each recording started, aside; the
    trace as points)."""
    a, b = _entities(a_path), _entities(b_path)
    assert set(a) == set(b)
    for d in (a, b):
        assert d["__properties"].pop("static RecordingInfo:start_time")
    for entity in b:
        if entity != TRACE:
            assert a[entity] == b[entity], entity
    np.testing.assert_array_equal(_trace_points(a), _trace_points(b))


@pytest.fixture(scope="module")
def iiwa_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, object]:
    """The default scenario (the iiwa, a pose task, a locked joint) recorded both ways."""
    tmp = tmp_path_factory.mktemp("recorder")
    sc = load_scenario(default_scenario_path())
    remote = run_scenario(sc, out_dir=tmp / "process", recorder="process")
    local = run_scenario(sc, out_dir=tmp / "thread", recorder="thread")
    return remote, local


def test_the_helper_writes_the_recording_made_in_process(iiwa_runs) -> None:
    remote, local = iiwa_runs
    a = _entities(remote.rrd_path)
    assert TRACE in a and any(e.startswith("world/arm/bodies/") for e in a) and "world/failures/j3" in a
    _same_recording(remote.rrd_path, local.rrd_path)
    timing = ("wall_time", "realtime_factor")
    assert {k: v for k, v in remote.summary.items() if k not in timing} == {k: v for k, v in local.summary.items()
                                                                              if k not in timing}
    assert not (remote.rrd_path.parent / PARTIAL_RRD_NAME).exists()
    assert RrdReader(remote.rrd_path).blueprints(), "the blueprint goes with it"


def test_the_helper_streams_the_run_in_chunks(iiwa_runs) -> None:
    """Rows reach the helper during the run (chunks of :data:`CHUNK_WALL` seconds), not at
    the end only: the recording holds more than one chunk per plotted entity."""
    remote, _ = iiwa_runs
    chunks = [c for c in RrdReader(remote.rrd_path).stream() if c.entity_path == "/measures/w" and not c.is_static]
    t, w = read_series(remote.rrd_path, "measures/w")
    assert sum(c.num_rows for c in chunks) == t.size == remote.summary["control_steps"]
    if remote.simulation.wall_time > 2 * helper.CHUNK_WALL:
        assert len(chunks) >= 2
    np.testing.assert_array_equal(w, remote.record.w)


def _settled_threads(tasks: Path, limit: float = 10.0) -> int:
    """The helper's thread count once its last run's streams have ended: it releases them
    after answering, and their threads end a moment later (the count unchanged for 0.5 s; at
    most ``limit`` seconds of waiting). 0 without ``/proc``."""
    if not tasks.is_dir():
        return 0
    last, same, deadline = -1, 0, time.monotonic() + limit
    while same < 10 and time.monotonic() < deadline:
        now = len(list(tasks.iterdir()))
        same, last = (same + 1, now) if now == last else (0, now)
        time.sleep(0.05)
    return last


def test_the_helper_is_started_once_and_reused(tmp_path: Path) -> None:
    first = helper.recorder(wait=True)
    assert first is not None and first.alive()
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    run_scenario(sc, out_dir=tmp_path / "warm", recorder="process")
    tasks = Path(f"/proc/{first.proc.pid}/task")
    threads = _settled_threads(tasks)
    for k in range(4):
        run_scenario(sc, out_dir=tmp_path / f"r{k}", recorder="process")
    assert helper.recorder() is first
    if tasks.is_dir():  # its recordings' streams are released too (Linux: threads in /proc)
        assert _settled_threads(tasks) <= threads
    assert os.getsid(first.proc.pid) != os.getsid(0), "a session of its own: a Ctrl-C does not reach it"


def test_auto_records_in_process_until_the_helper_is_ready(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    started: list[int] = []
    made: list[str] = []
    monkeypatch.setattr(helper, "_RECORDER", None)  # as in a fresh process (the module's helper lives on)
    real = helper.Recorder

    class Slow(real):  # type: ignore[misc, valid-type]
        def poll_ready(self, timeout: float = 0.0, *, warm: bool = False) -> bool:
            started.append(self.proc.pid)
            return False  # not ready yet

    monkeypatch.setattr(helper, "Recorder", Slow)
    monkeypatch.setattr(helper.RemoteStreamer, "__init__", lambda *a, **k: made.append("remote"))
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    res = run_scenario(sc, out_dir=tmp_path / "out")
    assert started and not made, "a helper was started, and the run recorded in-process"
    t, _ = read_series(res.rrd_path, "measures/w")
    assert t.size == res.summary["control_steps"]
    helper._RECORDER.stop()  # type: ignore[union-attr]


def test_a_helper_that_dies_is_a_one_line_write_error(tmp_path: Path) -> None:
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    res = run_scenario(sc, out_dir=tmp_path / "ok", recorder="process")
    rec = helper.recorder(wait=True)
    assert rec is not None
    sim = res.simulation
    stream = helper.RemoteStreamer(rec, tmp_path / "killed" / PARTIAL_RRD_NAME, model=sim.model, kinematics=sim.kinematics,
                                   model_path=sc.model_path, recording_name="killed", expected_steps=res.record.size)
    stream.send(res.record, 0, res.record.size // 2)
    rec.proc.kill()
    rec.proc.wait()
    with pytest.raises(RecordingWriteError, match="recording process ended") as err:
        stream.send(res.record, res.record.size // 2, res.record.size)
        stream.finish(complete=True, steps=res.record.size)
    assert "\n" not in str(err.value) and str(tmp_path / "killed") in str(err.value)
    again = run_scenario(sc, out_dir=tmp_path / "again", recorder="process")  # a new helper
    assert helper.recorder() is not rec and read_series(again.rrd_path, "measures/w")[0].size == res.record.size


def test_a_file_the_helper_cannot_make_is_a_write_error(tmp_path: Path) -> None:
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    res = run_scenario(sc, out_dir=None, log=False)
    rec = helper.recorder(wait=True)
    assert rec is not None
    (tmp_path / "a_file").write_text("not a folder")
    sim = res.simulation
    stream = helper.RemoteStreamer(rec, tmp_path / "a_file" / "run.rrd", model=sim.model, kinematics=sim.kinematics,
                                   model_path=sc.model_path, recording_name="x", expected_steps=res.record.size)
    with pytest.raises(RecordingWriteError, match="cannot write the recording") as err:
        stream.finish(complete=True, steps=0)
    assert "\n" not in str(err.value) and "a_file" in str(err.value)
    assert helper.recorder() is rec, "the helper carries on"


def test_an_unknown_recorder_is_an_input_error(tmp_path: Path) -> None:
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    with pytest.raises(InputError, match="recorder must be one of auto, process, thread"):
        run_scenario(sc, out_dir=tmp_path / "out", recorder="gpu")
    assert not (tmp_path / "out").exists()


_KILLED_PARENT = """
import os, signal, sys
from pathlib import Path
from ftcontrol.experiments.runner import run_scenario
from ftcontrol.io import recorder as helper
from ftcontrol.sim.scenario import load_scenario
sc = load_scenario(sys.argv[1])
res = run_scenario(sc, out_dir=None, log=False)
rec = helper.recorder(wait=True)
sim = res.simulation
s = helper.RemoteStreamer(rec, Path(sys.argv[2]), model=sim.model, kinematics=sim.kinematics, model_path=sc.model_path,
                          recording_name="killed", expected_steps=res.record.size)
s.send(res.record, 0, 40)
print(rec.proc.pid, flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_the_helper_completes_the_recording_of_a_killed_process(tmp_path: Path) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=1.0)
    partial = tmp_path / "out" / PARTIAL_RRD_NAME
    proc = subprocess.run([sys.executable, "-c", _KILLED_PARENT, str(sc), str(partial)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    # the helper held the same stderr: the run above returned once it had exited
    pid = int(proc.stdout.split()[0])
    stat = Path(f"/proc/{pid}/stat")
    if stat.exists():  # gone, or a zombie its new parent has not reaped yet
        assert stat.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    t, _ = read_series(partial, "measures/w")
    assert t.size == 40
    assert read_text_log(partial)[-1] == INCOMPLETE_MESSAGE
    assert "Traceback" not in proc.stderr, proc.stderr


_FULL_DISK = """
import sys
from pathlib import Path
from ftcontrol.experiments.runner import run_scenario
from ftcontrol.io.rerun_flush import RecordingWriteError
from ftcontrol.sim.scenario import load_scenario
sc = load_scenario(sys.argv[1])
run_scenario(sc, out_dir=Path(sys.argv[3]), recorder="process")  # the helper ready, on a disk with room
try:
    run_scenario(sc, out_dir=Path(sys.argv[2]), recorder="process")
except RecordingWriteError as exc:
    print("WRITE ERROR:", exc)
"""


def test_a_full_disk_under_the_helper_is_a_write_error(tmp_path: Path) -> None:
    """The helper's file writer on a full disk (a 64 KiB tmpfs): the run raises one
    :class:`RecordingWriteError` line, and neither it nor the helper hangs (three disks)."""
    if os.geteuid() != 0:
        pytest.skip("needs root and tmpfs mounts to make a full disk")
    sc = write_planar3r_scenario(tmp_path, duration=6.0)
    for attempt in range(3):
        disk = tmp_path / f"tiny{attempt}"
        disk.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True).returncode:
            pytest.skip("cannot mount a tmpfs")
        try:
            proc = subprocess.run([sys.executable, "-c", _FULL_DISK, str(sc), str(disk / "out"), str(tmp_path / f"ok{attempt}")],
                                  capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
            lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("WRITE ERROR:")]
            assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
            assert len(lines) == 1 and "disk" in lines[0], (proc.stdout, proc.stderr)
        finally:
            subprocess.run(["umount", str(disk)], capture_output=True)


def test_a_helper_that_cannot_start_is_not_started_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(helper, "_RECORDER", None)
    monkeypatch.setattr(helper, "_GAVE_UP", set())
    monkeypatch.setattr(sys, "executable", "/bin/false")  # a helper that exits at once
    assert helper.recorder(wait=True) is None
    assert helper.recorder() is None and os.getpid() in helper._GAVE_UP
    made = helper._RECORDER
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    res = run_scenario(sc, out_dir=tmp_path / "out", recorder="process")  # recorded in-process
    assert helper._RECORDER is made, "no second helper"
    assert read_series(res.rrd_path, "measures/w")[0].size == res.summary["control_steps"]


def test_close_ends_the_file_without_closing_properties(tmp_path: Path) -> None:
    """:meth:`RemoteStreamer.close` is the streamer's ``close``: what was sent, flushed, the
    file closed; no closing properties, no incomplete marker."""
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    res = run_scenario(sc, out_dir=None, log=False)
    rec = helper.recorder(wait=True)
    assert rec is not None
    sim = res.simulation
    path = tmp_path / "closed.rrd"
    stream = helper.RemoteStreamer(rec, path, model=sim.model, kinematics=sim.kinematics, model_path=sc.model_path,
                                   recording_name="closed", expected_steps=res.record.size)
    stream.send(res.record, 0, 30)
    stream.close()
    assert read_series(path, "measures/w")[0].size == 30
    assert INCOMPLETE_MESSAGE not in read_text_log(path)
    assert helper.recorder() is rec, "free for the next run"


_ONLY_OUT = """
import os, sys, tempfile
from pathlib import Path
made = []
real = tempfile.mkdtemp
def mkdtemp(*a, **k):
    path = real(*a, **k)
    made.append(os.path.abspath(path))
    return path
tempfile.mkdtemp = mkdtemp  # every temporary folder this process makes
from ftcontrol.experiments.runner import run_scenario
from ftcontrol.sim.scenario import load_scenario
sc = load_scenario(sys.argv[1])
run_scenario(sc, out_dir=Path(sys.argv[2]) / "thread", recorder="thread")  # cold caches: geometry, blueprint
run_scenario(sc, out_dir=Path(sys.argv[2]) / "process", recorder="process")  # and the helper's
print("MADE", *made)
"""


def test_recordings_write_nothing_outside_the_output_folder(tmp_path: Path) -> None:
    """A fresh process's first recordings build the arm's geometry and the blueprint's layout
    through throwaway files: in memory (Linux), neither a temporary folder nor anything in
    the system's temporary folder (``TMPDIR``, which the helper process inherits)."""
    sc = write_planar3r_scenario(tmp_path, duration=0.5)
    system_tmp, out = tmp_path / "system-tmp", tmp_path / "out"
    system_tmp.mkdir()
    proc = subprocess.run([sys.executable, "-c", _ONLY_OUT, str(sc), str(out)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(system_tmp)}, timeout=180)
    assert proc.returncode == 0, proc.stderr
    made = next(ln for ln in proc.stdout.splitlines() if ln.startswith("MADE")).split()[1:]
    assert made == [], made  # the geometry and the layout go through files in memory
    assert list(system_tmp.iterdir()) == []
    for run in ("thread", "process"):
        assert sorted(p.name for p in (out / run).iterdir()) == ["run.rrd", "summary.json"]
        assert read_series(out / run / "run.rrd", "measures/w")[0].size > 0


def test_rows_past_the_announced_steps_go_through_the_pipe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows within the announced steps go through the shared memory (the message carries none),
    the ones past them through the pipe, and the file is the one made in-process from the
    same chunks."""
    from ftcontrol.io.rerun_stream import RecordingStreamer

    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=1.0))
    res = run_scenario(sc, out_dir=None, log=False)
    rec = helper.recorder(wait=True)
    assert rec is not None
    sim, record = res.simulation, res.record
    n = record.size
    args = dict(model=sim.model, kinematics=sim.kinematics, model_path=sc.model_path, recording_name="long",
                expected_steps=n // 3)
    sent: list[tuple[object, ...]] = []
    real_send = rec.conn.send
    monkeypatch.setattr(rec.conn, "send", lambda msg: (sent.append(msg), real_send(msg))[1])
    remote = helper.RemoteStreamer(rec, tmp_path / "remote.rrd", **args)
    local = RecordingStreamer(tmp_path / "local.rrd", **args)
    cuts = [0, n // 4, n // 2, n]  # within, across and past the capacity (n // 3 + 1 rows)
    for a, b in zip(cuts, cuts[1:]):
        remote.send(record, a, b, record.failures)
        local.send(record, a, b, record.failures)
    remote.finish(complete=True, steps=n)
    local.finish(complete=True, steps=n)
    rows = [m for m in sent if m[0] == "rows"]
    assert [m[3] is None for m in rows] == ([True, False, False] if rec.rows is not None else [False] * 3)
    _same_recording(tmp_path / "remote.rrd", tmp_path / "local.rrd")


def test_a_helper_without_shared_memory_gets_the_rows_through_the_pipe(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(helper, "_RECORDER", None)  # a new helper for this test (the module's lives on)
    monkeypatch.setattr(helper.RowBuffer, "create", classmethod(lambda cls: None))
    sc = load_scenario(write_planar3r_scenario(tmp_path, duration=0.5))
    try:
        res = run_scenario(sc, out_dir=tmp_path / "pipe", recorder="process")
        assert helper._RECORDER is not None and helper._RECORDER.rows is None
    finally:
        if helper._RECORDER is not None:
            helper._RECORDER.stop()
    t, w = read_series(res.rrd_path, "measures/w")
    assert t.size == res.summary["control_steps"]
    np.testing.assert_array_equal(w, res.record.w)
