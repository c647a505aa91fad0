"""A recording's slow calls, run off the simulating thread, in order.

Some of what writing a recording takes is waiting, not computing: a flush waits for
Rerun's batcher and file writer threads to have written everything sent, the blueprint's
memory sink waits for the blueprint stream's batcher, and closing the file waits for its
footer (a manifest of every chunk) to be written. Waiting on the simulating thread would
add all of it to the run's wall time.

:class:`RecordingIO` hands such calls to one worker thread per process (started on first
use and reused by every recording, so that no run pays for starting a thread): they run
there one after the other in the order they were submitted, while the simulating thread
goes on; :meth:`RecordingIO.wait` waits for the last one and raises the first error any of
them raised. The GIL is free while Rerun writes, so the two threads overlap.

A recording's file writer can die on a full disk with a flush queued behind the failed
write, and that flush (and the stream's closing) then never returns (Rerun 0.41): waits
poll the disk (:func:`disk_is_full`) and give up rather than hang (:class:`WriterStuck`).

Rerun 0.41 also keeps every recording a process made (with its batcher and writer threads)
until ``rr.init``, even once nothing refers to it: :func:`release_recordings` frees them, so
a process running many logged runs (``compare``, a notebook, the benchmarks) keeps two idle
streams at most instead of two threads per stream ever made.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from pathlib import Path
from typing import Any

__all__ = ["FILE_FLUSH_TIMEOUT", "FLUSH_POLL", "RecordingIO", "RecordingSink", "RecordingWriteError", "WriterStuck",
           "disk_is_full", "recording_thread", "release_recordings"]

FLUSH_POLL = 1.0
"""Seconds between looks at the disk while waiting for a recording's writer."""
FILE_FLUSH_TIMEOUT = 300.0
"""Seconds a flush of a recording file may take before its writer is judged stuck."""


class _RecordingThread:
    """One daemon thread running submitted calls in order (a daemon, as a call stuck in a
    dead sink must not keep the interpreter from exiting)."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[tuple[Future[None], Callable[[], None]]] = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._run, name="ftcontrol-recording", daemon=True)
        self.thread.start()

    def submit(self, call: Callable[[], None]) -> Future[None]:
        future: Future[None] = Future()
        self._queue.put((future, call))
        return future

    def _run(self) -> None:
        while True:
            future, call = self._queue.get()
            if not future.set_running_or_notify_cancel():
                continue
            try:
                call()
            except BaseException as exc:  # handed to the future's result()
                future.set_exception(exc)
            else:
                future.set_result(None)


_THREAD: _RecordingThread | None = None
_THREAD_LOCK = threading.Lock()


def recording_thread() -> _RecordingThread:
    """The process's recording thread (started on first use; a new one in a forked child)."""
    global _THREAD
    with _THREAD_LOCK:
        if _THREAD is None or not _THREAD.thread.is_alive():
            _THREAD = _RecordingThread()
        return _THREAD


class WriterStuck(TimeoutError):
    """:meth:`RecordingIO.wait` gave up on a call that did not return (see ``give_up``)."""


class RecordingIO:
    """The slow calls of one recording, run in order on :func:`recording_thread`."""

    def __init__(self) -> None:
        self._last: Future[None] | None = None
        self._error: BaseException | None = None

    def submit(self, call: Callable[[], None]) -> None:
        """Run ``call()`` after the calls submitted before it (its error is kept for :meth:`wait`)."""
        def run() -> None:
            try:
                call()
            except BaseException as exc:  # handed to wait()
                if self._error is None:
                    self._error = exc

        self._last = recording_thread().submit(run)

    def wait(self, give_up: Callable[[], bool] | None = None, poll: float = FLUSH_POLL) -> None:
        """Wait until every call submitted so far has run; raise the first error one raised.

        ``give_up()`` is asked every ``poll`` seconds while a call is running: once it says
        True, :class:`WriterStuck` is raised and the call is left running (a call stuck in a
        dead Rerun sink never returns; the thread is a daemon)."""
        if self._last is not None:
            while True:
                try:
                    self._last.result(timeout=None if give_up is None else poll)
                    break
                except FutureTimeout:
                    if give_up is not None and give_up():
                        raise WriterStuck("a call of the recording thread did not return") from None
            self._last = None
        error, self._error = self._error, None
        if error is not None:
            raise error


def disk_is_full(path: str | Path, reserve: int = 1 << 20) -> bool:
    """Whether the file system holding the file ``path`` has less than ``reserve`` bytes free
    (or its folder is gone)."""
    try:
        st = os.statvfs(Path(path).parent)
    except OSError:
        return True
    return st.f_bavail * st.f_frsize < reserve


class RecordingWriteError(OSError):
    """The recording could not be written (the disk is full, the folder went away): one line,
    not a traceback; the run's summary still says what was simulated."""


_ABANDONED: list[Any] = []  # recording streams whose sink died: never closed nor dropped


class RecordingSink:
    """One recording stream's flushes and closing, on its :class:`RecordingIO`, turning a
    dead or stuck file writer into a :class:`RecordingWriteError` instead of a hang.

    Args:
        rec: the :class:`rerun.RecordingStream`.
        path: its ``.rrd`` file (whose disk is watched), or None (a live stream only).
        flush_timeout: seconds a flush may take in all.
    """

    def __init__(self, rec: Any, path: str | Path | None, flush_timeout: float) -> None:
        self.rec, self.path, self.flush_timeout = rec, path, flush_timeout
        self.io = RecordingIO()
        self.failed: RecordingWriteError | None = None

    def fail(self, reason: str) -> RecordingWriteError:
        """The stream's write error (the first one stays)."""
        if self.failed is None:
            self.failed = RecordingWriteError(f"cannot write the recording {self.path}: {reason}")
        return self.failed

    def _disk_full(self) -> bool:
        return self.path is not None and disk_is_full(self.path)

    def flush(self) -> None:
        """Flush the stream's sinks (on the calling thread), in steps of :data:`FLUSH_POLL`
        seconds: given up once the disk is full or :attr:`flush_timeout` has passed."""
        if self.failed is not None:
            raise self.failed
        waited = 0.0
        while True:
            step = min(FLUSH_POLL, self.flush_timeout - waited)
            try:
                self.rec.flush(timeout_sec=step)
                return
            except RuntimeError as exc:
                waited += step
                stuck = "timed out" in str(exc)
                if stuck and waited < self.flush_timeout and not self._disk_full():
                    continue
                if not stuck:
                    raise self.fail(f"{exc} (is the disk full?)") from None
                raise self.fail("the disk is full" if waited < self.flush_timeout else
                                f"its writer did not finish a flush in {self.flush_timeout:g} s") from None

    def start_flush(self) -> None:
        """Flush on the recording thread (after what was submitted before)."""
        self.io.submit(self.flush)

    def wait(self) -> None:
        """Wait for the calls submitted so far (raise the first error one raised); one stuck
        while the disk is full is given up: a :class:`RecordingWriteError`."""
        try:
            self.io.wait(give_up=self._disk_full if self.path is not None else None)
        except WriterStuck:
            self.abandon()
            raise self.fail("the disk is full") from None

    def close(self, *, release: bool = True) -> None:
        """The file's closing (its footer): disconnect the stream, or abandon it if it failed;
        then (``release``) free the streams of earlier runs (:func:`release_recordings`)."""
        if self.failed is None:
            self.rec.disconnect()
            if release:
                release_recordings()  # the streams of earlier runs (this one is still referred to)
        else:
            self.abandon()

    def abandon(self) -> None:
        """Leave a stream whose sink died open: its disconnect (or drop, or Rerun's own
        shutdown at exit) can wait forever on its dead file writer."""
        if not any(r is self.rec for r in _ABANDONED):
            _ABANDONED.append(self.rec)
            import rerun as rr

            rr.unregister_shutdown()


def release_recordings() -> None:
    """Free the recordings nothing refers to any more (Rerun keeps them, each with two
    threads, until the next ``rr.init``): Rerun's own sweep
    (``flush_and_cleanup_orphaned_recordings``), keeping the global recording (which that
    sweep would clear). Skipped while a stream was abandoned: the sweep flushes every
    recording, and a flush of one whose writer died never returns."""
    if _ABANDONED:
        return
    import rerun as rr

    try:
        from rerun_bindings import flush_and_cleanup_orphaned_recordings
    except ImportError:  # pragma: no cover - another SDK layout
        return
    keep = rr.get_global_data_recording()
    try:
        flush_and_cleanup_orphaned_recordings()
    except RuntimeError:  # another recording's flush failed: its owner hears of it
        pass
    finally:
        if keep is not None:
            rr.set_global_data_recording(keep)
