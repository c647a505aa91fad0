"""A run's recording made in a helper process of its own, while the run is simulated.

Writing a recording on the simulating thread costs a default run (0.09 s) about 14 ms: the
Rerun work of one recording (some 35 calls building and sending chunks, the blueprint, the
flushes and the file's footer), which the GIL keeps from overlapping the simulation, on
whichever thread of the process it runs. A helper process has a GIL of its own:
:class:`RemoteStreamer` hands it the trace's new rows every :data:`CHUNK_WALL` seconds of
the run (copied into memory both processes map, :mod:`ftcontrol.io.shared_rows`; through
the pipe where there is none), and it runs the same :class:`~ftcontrol.io.rerun_stream.RecordingStreamer` with
them on the machine's other core while the run goes on, so that after the run only its
last rows, the closing properties and the file's footer remain to be written. The file is
the same as the one written in-process (``tests/io/test_recorder.py``). The helper's own
side is :mod:`ftcontrol.io.recorder_helper`.

One helper per process (:func:`recorder`), started by the first run that asks for it and
reused by the runs after it, ended when the process exits. Starting it takes about a
second: its imports (then it says ``ready``: it takes a recording) and loading its compiled
pose replay (then ``warm``). With ``recorder="auto"`` (see
:func:`~ftcontrol.experiments.runner.run_scenario`) a run uses it only once it is warm and
records in-process before: a process running several logged runs (``ftcontrol compare``, a
notebook, the benchmarks) gains from the second or third run on. ``ftcontrol run`` starts
it first thing and records there (``recorder="process"``: once it is ready), so that the
helper starts while the command imports the simulation and builds the run.

Signals and crashes: the helper runs in a session of its own, so that a Ctrl-C or a
terminal's hang-up reaches only the simulating process, which decides what it means (an
interrupted run's recording is completed as such). When its pipe closes without a
``finish`` (the simulating process was killed or crashed) the helper completes the
recording it was making as incomplete (it stays ``run.partial.rrd``) and exits. A helper
that dies is a :class:`~ftcontrol.io.rerun_flush.RecordingWriteError` of the run it was
recording, and the next run starts another.
"""

from __future__ import annotations

import atexit
import os
import pickle
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.io.rerun_flush import FILE_FLUSH_TIMEOUT, FLUSH_POLL, RecordingWriteError
from ftcontrol.io.shared_rows import RowBuffer
from ftcontrol.sim.trace import RunTrace

__all__ = ["CHUNK_WALL", "READY_TIMEOUT", "Recorder", "RecorderError", "RemoteStreamer", "recorder", "remote_streamer",
           "starting"]

CHUNK_WALL = 0.05
"""Wall-clock seconds between two sends of rows to the helper (the runner's default chunk
period for a run it records: a killed process loses at most this much of the recording)."""

READY_TIMEOUT = 60.0
"""Seconds :func:`recorder` waits for a helper to start when asked to wait."""

_FIELDS = RunTrace.ARRAYS
"""Every per-step array of a :class:`~ftcontrol.sim.trace.RunTrace` (all are sent)."""


class RecorderError(RuntimeError):
    """The helper failed other than by not being able to write (a bug): its traceback."""


class Recorder:
    """The helper process and the simulating process's end of its pipe."""

    def __init__(self) -> None:
        ours, theirs = socket.socketpair()
        root = str(Path(__file__).resolve().parents[2])  # the folder holding the ftcontrol package
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}
        self.rows = RowBuffer.create()  # the runs' rows go through shared memory (None: the pipe)
        fds = (theirs.fileno(),) if self.rows is None else (theirs.fileno(), self.rows.fd)
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "ftcontrol.io.recorder_helper", *map(str, fds)], pass_fds=fds,
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=env, start_new_session=True)
        except BaseException:
            if self.rows is not None:
                self.rows.close()
            raise
        finally:
            theirs.close()
        self.conn = Connection(ours.detach())
        self.pid = os.getpid()
        self.ready = False  # it has said "ready": it takes a recording
        self.warm = False  # it has said "warm" too: its compiled pose replay is loaded
        self.busy = False  # a recording is open in the helper (sent "open", no "done" read yet)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def poll_ready(self, timeout: float = 0.0, *, warm: bool = False) -> bool:
        """Whether the helper has started (its imports done: it takes a recording) and, with
        ``warm``, has loaded its compiled pose replay too (a recording's first chunk then
        waits for nothing); waiting up to ``timeout`` seconds for it."""
        deadline = time.monotonic() + timeout
        while not (self.ready and (self.warm or not warm)) and self.alive():
            try:
                if self.conn.poll(max(0.0, min(0.5, deadline - time.monotonic()))):
                    self.note(self.conn.recv())
                    continue
            except (EOFError, OSError):  # it closed its end: it is ending
                try:
                    self.proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
                return False
            if time.monotonic() >= deadline:
                break
        return self.ready and (self.warm or not warm) and self.alive()

    def note(self, msg: tuple[Any, ...]) -> None:
        """Take the helper's ``ready`` (started) or ``warm`` (replay loaded) message."""
        if msg == ("ready",):
            self.ready = True
        elif msg == ("warm",):
            self.ready = self.warm = True

    def stop(self) -> None:
        """Close the pipe (a helper with a recording open completes it, as incomplete, and
        exits) and reap the helper: killed if it does not end within a few seconds (or at
        once while it is still starting)."""
        self.conn.close()
        try:
            self.proc.wait(timeout=30.0 if self.busy else 2.0 if self.ready else 0.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.rows is not None:
            self.rows.close()


_RECORDER: Recorder | None = None
_LOCK = threading.RLock()
_GAVE_UP: set[int] = set()  # processes whose helper died before it was ready (or could not start)


def recorder(*, start: bool = True, wait: bool = False, warm: bool = False) -> Recorder | None:
    """This process's helper if it is ready (and ``warm``, see :meth:`Recorder.poll_ready`)
    and not recording (None otherwise); ``start``: start one if there is none (or it died);
    ``wait``: wait up to :data:`READY_TIMEOUT` seconds for it to be so. A helper made before a fork belongs to the parent: the child
    starts its own. A helper that dies before it is ready is not started again in this
    process. None on Windows (no helper there: runs record in-process)."""
    global _RECORDER
    if sys.platform == "win32":
        return None
    with _LOCK:
        rec = _RECORDER
        if rec is not None:
            _give_up_if_dead(rec)
        if rec is not None and (rec.pid != os.getpid() or not rec.alive()):
            rec = None
        if rec is None and start and os.getpid() not in _GAVE_UP:
            if _RECORDER is None or _RECORDER.pid != os.getpid():
                atexit.register(_stop)
            try:
                rec = _RECORDER = Recorder()
            except OSError:  # no process to be had (a limit): in-process
                _GAVE_UP.add(os.getpid())
                return None
        if rec is None or rec.busy:
            return None
        if rec.poll_ready(READY_TIMEOUT if wait else 0.0, warm=warm):
            return rec
        _give_up_if_dead(rec)
        return None


def starting() -> bool:
    """Whether this process has a helper that is alive (ready or still starting)."""
    rec = _RECORDER
    return rec is not None and rec.pid == os.getpid() and rec.alive()


def _give_up_if_dead(rec: Recorder) -> None:
    """A helper of this process that died before it was ready: none is started again here
    (it could not even start: this process records in-process)."""
    if rec.pid == os.getpid() and not rec.ready and not rec.alive():
        _GAVE_UP.add(os.getpid())


def remote_streamer(path: Path, *, wait: bool = False, **kwargs: Any) -> RemoteStreamer | None:
    """A :class:`RemoteStreamer` for ``path`` on this process's helper (started if need be;
    ``wait``: for it to be ready, else it must be warm already), or None if it is not or is
    recording another run (the caller records in-process)."""
    with _LOCK:
        rec = recorder(wait=wait, warm=not wait)
        return None if rec is None else RemoteStreamer(rec, path, **kwargs)


def _stop() -> None:
    rec = _RECORDER
    if rec is not None and rec.pid == os.getpid():
        rec.stop()


class RemoteStreamer:
    """:class:`~ftcontrol.io.rerun_stream.RecordingStreamer`'s interface for a run the helper
    records (file only: no live viewer). Arguments as the streamer's (``path`` made
    absolute: the helper may not share the working folder later); the arm goes as the
    pickled model and what rebuilds the same :class:`~ftcontrol.core.kinematics.ArmKinematics`.

    Errors of the helper come back as they happen and are raised by the next :meth:`send`,
    or by :meth:`wait`: a :class:`RecordingWriteError` for a file that cannot be written (or
    a helper that died), a :class:`RecorderError` otherwise."""

    chunk_wall = CHUNK_WALL

    def __init__(self, rec: Recorder, path: Path, *, model: Any, kinematics: Any, **kwargs: Any) -> None:
        self._rec, self.path, self.sent = rec, Path(os.path.abspath(path)), 0
        self._finishing = False
        self._error: BaseException | None = None
        kin = kinematics
        arm = (pickle.dumps(model), kin.site_name, kin.task, kin.scale, tuple(kin.joint_names))
        # the helper's trace holds rows [0, capacity); they go through the shared memory (its
        # size in bytes sent with them; None: through the pipe), any beyond (more steps than
        # announced) through the pipe
        self._capacity = max(int(kwargs.get("expected_steps", 0)), 0) + 1
        self._shared = None if rec.rows is None else rec.rows.trace(tuple(kin.joint_names), self._capacity)
        shared_size = None if self._shared is None or rec.rows is None else rec.rows.size
        rec.busy = True
        self._send(("open", str(self.path), kwargs, arm, self._capacity, shared_size))

    def _send(self, msg: tuple[Any, ...]) -> None:
        try:
            self._rec.conn.send(msg)
        except OSError:
            raise self._died() from None

    def _died(self) -> RecordingWriteError:
        self._rec.busy = False
        code = self._rec.proc.poll()
        how = "ended" if code is None else f"ended with status {code}"
        return RecordingWriteError(f"cannot write the recording {self.path}: its recording process {how}")

    def _take(self, msg: tuple[Any, ...]) -> None:
        """Keep the first error the helper reported (and note its ``warm``)."""
        self._rec.note(msg)
        if msg[0] in ("error", "done") and msg[1] is not None and self._error is None:
            kind, text = msg[1]
            self._error = RecordingWriteError(text) if kind == "write" else RecorderError(text)

    def _raise(self) -> None:
        error, self._error = self._error, None
        if error is not None:
            raise error

    def send(self, record: Any, start: int, stop: int, events: Any = (), *, flush: bool = True) -> None:
        """Send rows ``[start, stop)`` of ``record`` and the failure events so far (raises
        what the helper reported since the last call)."""
        try:
            while self._rec.conn.poll():
                self._take(self._rec.conn.recv())
        except (EOFError, OSError):
            raise self._died() from None
        self._raise()
        if stop > start:
            shared = self._shared
            if shared is not None and stop <= self._capacity:
                for name in _FIELDS:
                    getattr(shared, name)[start:stop] = getattr(record, name)[start:stop]
                arrays = None  # in the shared memory
            else:
                arrays = {name: np.asarray(getattr(record, name)[start:stop]) for name in _FIELDS}
            self._send(("rows", start, stop, arrays, list(events), flush))
            self.sent = stop

    def finish(self, *, complete: bool, steps: int, wait: bool = True) -> None:
        """The closing properties, the incomplete marker, the footer (as the streamer's);
        with ``wait=False`` :meth:`wait` waits for them."""
        self._send(("finish", complete, steps))
        self._finishing = True
        if wait:
            self.wait()

    def wait(self) -> None:
        """Wait until the helper has completed the file (raise the first error it reported).
        A helper silent for longer than its own writer's time-outs
        (:data:`~ftcontrol.io.rerun_flush.FILE_FLUSH_TIMEOUT`, a minute more) is stuck: it is
        killed, and that is the run's write error."""
        silent = 0.0
        while self._finishing:
            try:
                if not self._rec.conn.poll(FLUSH_POLL):
                    silent += FLUSH_POLL
                    if silent > FILE_FLUSH_TIMEOUT + 60.0:
                        self._rec.proc.kill()
                    continue
                msg = self._rec.conn.recv()
            except (EOFError, OSError):
                self._finishing = False
                raise self._died() from None
            self._take(msg)
            if msg[0] == "done":
                self._finishing = self._rec.busy = False
        self._raise()

    def close(self) -> None:
        """Flush what was sent and close the file, without closing properties (as the
        streamer's ``close``); waits for it."""
        self._send(("close",))
        self._finishing = True
        self.wait()
