"""A recording's flush run in the background: started once a chunk is sent, waited for
before the next one.

A flush waits for Rerun's batcher and file writer threads to have written everything
sent; the threads hand over through spinning channels, so even an empty flush takes a
fraction of a millisecond of waiting. :class:`BackgroundFlush` runs it in a thread of its
own (the GIL is free while Rerun flushes): the caller starts it after sending a chunk and
waits for it before sending the next one, by which time it is long done. What is on disk
when a run is killed stays the same: every chunk but the one sent last.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

__all__ = ["BackgroundFlush"]


class BackgroundFlush:
    """Runs ``flush()`` in a background thread on :meth:`start`; :meth:`wait` waits for the
    last one to end and raises what it raised."""

    def __init__(self, flush: Callable[[], None], name: str = "ftcontrol-recording-flush") -> None:
        self._flush = flush
        self._name = name
        self._cv = threading.Condition()
        self._pending = False
        self._stop = False
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start a flush (after the last one)."""
        with self._cv:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
            self._pending = True
            self._cv.notify_all()

    def wait(self) -> None:
        """Wait for the flush started last; re-raise its error."""
        with self._cv:
            while self._pending:
                self._cv.wait()
            error, self._error = self._error, None
        if error is not None:
            raise error

    def close(self) -> None:
        """Wait for the last flush and end the thread (its error, if any, is raised)."""
        try:
            self.wait()
        finally:
            with self._cv:
                self._stop = True
                self._cv.notify_all()
            if self._thread is not None:
                self._thread.join()
                self._thread = None

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._pending and not self._stop:
                    self._cv.wait()
                if not self._pending:
                    return
            error: BaseException | None = None
            try:
                self._flush()
            except BaseException as exc:  # handed to wait()
                error = exc
            with self._cv:
                self._error = error
                self._pending = False
                self._cv.notify_all()
