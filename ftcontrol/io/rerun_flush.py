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

:class:`BackgroundFlush` is the flush of the chunk sent last: started once a chunk is sent,
waited for before the next one. What is on disk when a run is killed stays the same: every
chunk but the one sent last.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future

__all__ = ["BackgroundFlush", "RecordingIO", "recording_thread"]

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

    def wait(self) -> None:
        """Wait until every call submitted so far has run; raise the first error one raised."""
        if self._last is not None:
            self._last.result()
            self._last = None
        error, self._error = self._error, None
        if error is not None:
            raise error


class BackgroundFlush:
    """Runs ``flush()`` on the recording's :class:`RecordingIO` on :meth:`start`;
    :meth:`wait` waits for it (and everything submitted before) and raises what it raised."""

    def __init__(self, flush: Callable[[], None], io: RecordingIO | None = None) -> None:
        self._flush = flush
        self.io = RecordingIO() if io is None else io

    def start(self) -> None:
        """Start a flush (after what was submitted before)."""
        self.io.submit(self._flush)

    def wait(self) -> None:
        """Wait for the flush started last; re-raise its error."""
        self.io.wait()

    def close(self) -> None:
        """Wait for the last flush (its error, if any, is raised)."""
        self.wait()
