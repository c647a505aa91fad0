"""The recording thread (:mod:`ftcontrol.io.rerun_flush`): calls run in order, off the
calling thread, on one thread shared by every recording; errors reach ``wait``."""

from __future__ import annotations

import threading

import pytest

from ftcontrol.io.rerun_flush import BackgroundFlush, RecordingIO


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


def test_background_flush_waits_for_its_flush() -> None:
    flushed = threading.Event()
    flush = BackgroundFlush(flushed.set)
    flush.start()
    flush.wait()
    assert flushed.is_set()
    flush.close()
