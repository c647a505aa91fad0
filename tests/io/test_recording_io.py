"""The recording thread (:mod:`ftcontrol.io.rerun_flush`): calls run in order, off the
calling thread, on one thread shared by every recording; errors reach ``wait``; a stuck
file writer becomes a write error, not a hang; logged runs leave no Rerun streams behind."""

from __future__ import annotations

import os
import threading

import pytest
from conftest import SCENARIOS

from ftcontrol.experiments.runner import run_scenario
from ftcontrol.io.rerun_flush import RecordingIO, RecordingSink, RecordingWriteError, WriterStuck, disk_is_full
from ftcontrol.io.rerun_read import read_series
from ftcontrol.sim.scenario import load_scenario


@pytest.fixture(autouse=True)
def _no_abandoned_streams(monkeypatch) -> None:
    """Streams the tests here abandon (fakes) stay out of the process's list."""
    from ftcontrol.io import rerun_flush

    monkeypatch.setattr(rerun_flush, "_ABANDONED", [])


def test_calls_run_in_order_on_one_shared_thread() -> None:
    seen: list[tuple[int, int]] = []
    gate = threading.Event()
    a, b = RecordingIO(), RecordingIO()
    a.submit(lambda: gate.wait(10))  # holds the thread: the next calls queue behind it
    for i in range(5):
        (a if i % 2 else b).submit(lambda i=i: seen.append((i, threading.get_ident())))
    assert seen == []  # nothing ran on the calling thread
    gate.set()
    a.wait()
    b.wait()
    assert [i for i, _ in seen] == list(range(5))
    assert len({ident for _, ident in seen}) == 1 and seen[0][1] != threading.get_ident()


def test_first_error_reaches_wait_once() -> None:
    io = RecordingIO()
    ran: list[str] = []

    def fail(msg: str) -> None:
        ran.append(msg)
        raise OSError(msg)

    io.submit(lambda: fail("disk full"))
    io.submit(lambda: fail("second"))
    io.submit(lambda: ran.append("after"))  # later calls still run
    with pytest.raises(OSError, match="disk full"):
        io.wait()
    assert ran == ["disk full", "second", "after"]
    io.wait()  # the error was handed over once


def test_wait_gives_up_on_a_stuck_call_only_when_told() -> None:
    io = RecordingIO()
    gate = threading.Event()
    io.submit(lambda: gate.wait(30))  # a call that does not return (a dead sink's flush)
    asked: list[int] = []
    with pytest.raises(WriterStuck):
        io.wait(give_up=lambda: asked.append(1) is None and len(asked) >= 3, poll=0.01)
    assert len(asked) == 3 and not gate.is_set()
    gate.set()
    io.wait()  # the call returns: nothing left to raise


class _StuckStream:
    """A recording stream whose flush times out at once, as Rerun's does on a dead file writer."""

    def __init__(self) -> None:
        self.waits: list[float] = []
        self.disconnected = False

    def flush(self, timeout_sec: float) -> None:
        self.waits.append(timeout_sec)
        raise RuntimeError("Flush timed out - not all log messages were sent")

    def disconnect(self) -> None:
        self.disconnected = True


def test_a_stuck_flush_on_a_full_disk_is_a_write_error(tmp_path, monkeypatch) -> None:
    stream = _StuckStream()
    monkeypatch.setattr("ftcontrol.io.rerun_flush.disk_is_full", lambda path: len(stream.waits) >= 4)
    sink = RecordingSink(stream, tmp_path / "run.rrd", flush_timeout=1e9)
    with pytest.raises(RecordingWriteError, match="the disk is full"):
        sink.flush()
    assert len(stream.waits) == 4  # waited while the disk had room, gave up once it was full
    with pytest.raises(RecordingWriteError):
        sink.flush()  # a failed stream is not flushed again
    assert len(stream.waits) == 4
    sink.close()
    assert not stream.disconnected  # a dead sink's disconnect could wait forever: left open


def test_a_stuck_flush_times_out_without_a_full_disk(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr("ftcontrol.io.rerun_flush.disk_is_full", lambda path: False)
    stream = _StuckStream()
    sink = RecordingSink(stream, tmp_path / "run.rrd", flush_timeout=2.5)
    with pytest.raises(RecordingWriteError, match="did not finish a flush in 2.5 s"):
        sink.flush()
    assert stream.waits == [1.0, 1.0, 0.5]  # the timeout in all, in steps of FLUSH_POLL


def test_other_flush_errors_fail_at_once(tmp_path) -> None:
    stream = _StuckStream()
    stream.flush = lambda timeout_sec: (_ for _ in ()).throw(RuntimeError("File-writer thread shut down"))
    sink = RecordingSink(stream, tmp_path / "run.rrd", flush_timeout=1e9)
    with pytest.raises(RecordingWriteError, match="File-writer thread shut down"):
        sink.flush()


def test_disk_is_full_reads_the_file_system(tmp_path) -> None:
    assert not disk_is_full(tmp_path / "run.rrd", reserve=1)
    assert disk_is_full(tmp_path / "run.rrd", reserve=1 << 62)
    assert disk_is_full(tmp_path / "gone" / "run.rrd")  # its folder went away


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads in /proc (Linux)")
def test_logged_runs_leave_no_streams_behind(tmp_path) -> None:
    """Rerun 0.41 keeps every recording (a batcher and a writer thread each) until the next
    ``rr.init``, and a blueprint stream with a memory sink forever: five more logged runs in
    one process must not add a thread (nor keep the user's global recording from working)."""
    import rerun as rr

    user = rr.RecordingStream("someone-else")
    before = rr.set_global_data_recording(user)
    try:
        sc = load_scenario(SCENARIOS / "planar3r_hold.toml")
        run_scenario(sc, out_dir=tmp_path / "warm", log=True, recorder="thread")
        start = _threads()
        for k in range(5):
            res = run_scenario(sc, out_dir=tmp_path / f"run{k}", log=True, recorder="thread")
            t, _ = read_series(tmp_path / f"run{k}" / "run.rrd", "joints/q", 0)
            assert t.size == res.record.size  # each file still whole
        assert _threads() <= start
        now = rr.get_global_data_recording()
        assert now is not None and now.get_recording_id() == user.get_recording_id()
    finally:
        rr.set_global_data_recording(before)


def test_release_skips_the_sweep_while_a_stream_is_abandoned(monkeypatch) -> None:
    """The sweep flushes every recording; one whose file writer died never finishes a flush."""
    import rerun_bindings

    from ftcontrol.io import rerun_flush

    swept: list[int] = []
    monkeypatch.setattr(rerun_bindings, "flush_and_cleanup_orphaned_recordings", lambda: swept.append(1))
    rerun_flush.release_recordings()
    assert swept == [1]
    monkeypatch.setattr(rerun_flush, "_ABANDONED", [object()])
    rerun_flush.release_recordings()
    assert swept == [1]
