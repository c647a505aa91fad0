"""The recording thread (:mod:`ftcontrol.io.rerun_flush`): calls run in order, off the
calling thread, on one thread shared by every recording; errors reach ``wait``."""

from __future__ import annotations

import threading

import pytest

from ftcontrol.io.rerun_flush import RecordingIO, RecordingSink, RecordingWriteError, WriterStuck, disk_is_full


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
