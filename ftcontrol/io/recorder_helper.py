"""The recording helper process's side of :mod:`ftcontrol.io.recorder`: it is started as
``python -m ftcontrol.io.recorder_helper <socket fd> [<shared rows fd>]``, says ``ready``
once its imports are done and ``warm`` once its compiled pose replay is loaded, then makes
the recordings the simulating process opens, one at a time, with a
:class:`~ftcontrol.io.rerun_stream.RecordingStreamer` fed from its copy of the trace (the
rows in the shared memory of :mod:`ftcontrol.io.shared_rows`, or sent through the pipe).
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import traceback
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.io.rerun_flush import RecordingWriteError, release_recordings
from ftcontrol.io.shared_rows import RowView
from ftcontrol.sim.trace import RunTrace

__all__: list[str] = []

_FIELDS = RunTrace.ARRAYS
_ARMS: dict[Any, tuple[Any, Any]] = {}  # the helper's arms, by what rebuilds them


def _arm(arm: tuple[Any, ...]) -> tuple[Any, Any]:
    from ftcontrol.core.kinematics import ArmKinematics

    if arm not in _ARMS:
        if len(_ARMS) >= 8:
            _ARMS.clear()
        model = pickle.loads(arm[0])
        _ARMS[arm] = (model, ArmKinematics(model, arm[1], arm[2], arm[3], arm[4]))
    return _ARMS[arm]


def _error(exc: BaseException) -> tuple[str, str]:
    if isinstance(exc, RecordingWriteError):
        return ("write", str(exc))
    return ("other", "the recording process failed:\n" + "".join(traceback.format_exception(exc)).rstrip())


class _Helper:
    """The helper's state: the recording open (its streamer and its copy of the trace), and
    the first error it raised (reported at once, and again with the ``done``)."""

    def __init__(self, conn: Connection, shared: RowView | None = None) -> None:
        self.conn, self.shared = conn, shared
        self.streamer: Any = None
        self.trace: Any = None
        self.error: tuple[str, str] | None = None

    def handle(self, msg: tuple[Any, ...]) -> None:
        kind = msg[0]
        try:
            if kind == "open":
                self.streamer, self.error = None, None
                try:
                    self.open(*msg[1:])
                except OSError as exc:  # the file cannot be made (its folder, a permission)
                    raise RecordingWriteError(f"cannot write the recording {msg[1]}: {exc.strerror or exc}") from None
            elif kind == "rows" and self.error is None:
                self.rows(*msg[1:])
            elif kind == "finish":
                self.end(lambda st: st.finish(complete=msg[1], steps=msg[2]))
            elif kind == "close":
                self.end(lambda st: st.close())
        except Exception as exc:
            if self.error is None:
                self.error = _error(exc)
                self.conn.send(("error", self.error))

    def open(self, path: str, kwargs: dict[str, Any], arm: tuple[Any, ...], capacity: int,
             shared_size: int | None) -> None:
        """A recording of the arm ``arm`` at ``path``; its trace holds ``capacity`` rows, in the
        shared memory the simulating process writes (``shared_size``: its bytes now) or, with
        None, sent through the pipe."""
        from ftcontrol.io.rerun_stream import RecordingStreamer

        model, kin = _arm(arm)
        names = tuple(kin.joint_names)
        if shared_size is not None and self.shared is not None:
            self.trace = self.shared.trace(names, capacity, shared_size)
        else:
            self.trace = RunTrace.allocate(names, capacity)
        self.streamer = RecordingStreamer(Path(path), model=model, kinematics=kin, **kwargs)
        self.streamer.defer_release = True

    def rows(self, start: int, stop: int, arrays: dict[str, Any] | None, events: list[Any], flush: bool) -> None:
        """Rows ``[start, stop)``: in ``arrays``, or (None) in the shared memory already."""
        tr = self.trace
        if stop > tr.t.shape[0]:  # more steps than announced: grow (filled as allocated; a copy of shared rows)
            more = RunTrace.allocate(tr.joint_names, stop - tr.t.shape[0])
            for name in _FIELDS:
                setattr(tr, name, np.concatenate([getattr(tr, name), getattr(more, name)]))
        for name, values in (arrays or {}).items():
            getattr(tr, name)[start:stop] = values
        tr.size, tr.failures = stop, list(events)
        self.streamer.send(tr, start, stop, events, flush=flush)

    def end(self, close: Any) -> None:
        """Complete the file with ``close(streamer)`` (closed even after an error) and answer
        ``done`` with the first error."""
        streamer, self.streamer = self.streamer, None
        try:
            if streamer is not None:
                close(streamer)
        except Exception as exc:
            self.error = self.error or _error(exc)
        if streamer is None and self.error is None:
            self.error = ("write", "the recording was not opened")
        self.conn.send(("done", self.error))
        if streamer is not None:  # what nothing waits for, once answered
            streamer.release()  # the blueprint stream, the streams of earlier runs
            failed = streamer.failed
            del streamer
            if not failed:
                release_recordings()  # and this run's, nothing refers to it now: an idle helper holds no stream

    def abort(self) -> None:
        """The simulating process went away: complete its recording as incomplete."""
        if self.streamer is not None:
            try:
                self.streamer.finish(complete=False, steps=self.trace.size)
                self.streamer.release()
            except Exception:  # nobody left to tell
                pass


_WARM_XML = '<mujoco><worldbody><body><joint name="j"/><geom size=".1"/><site name="ee"/></body></worldbody></mujoco>'


def _warm_up() -> None:
    """The compiled pose replay (from numba's cache), loaded after saying ``ready`` and before
    saying ``warm``: a run opened meanwhile (``ftcontrol run`` opens its recording as soon
    as the helper is ready) waits for it in the helper, not in the simulating process."""
    import mujoco

    from ftcontrol.core.kinematics import ArmKinematics
    from ftcontrol.io.rerun_arm import replay_kinematics

    model = mujoco.MjModel.from_xml_string(_WARM_XML)
    replay_kinematics(model, ArmKinematics(model, "ee", "position"), np.zeros((2, 1)))


def _serve(conn: Connection, rows: RowView | None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only sent on purpose: a session of its own
    import ftcontrol.io.rerun_stream  # noqa: F401

    conn.send(("ready",))
    _warm_up()
    try:
        conn.send(("warm",))
    except OSError:  # the simulating process went away meanwhile: what it sent is still to be read
        pass
    helper = _Helper(conn, rows)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        helper.handle(msg)
    helper.abort()


if __name__ == "__main__":
    _conn = Connection(int(sys.argv[1]))
    try:
        _serve(_conn, RowView(int(sys.argv[2])) if len(sys.argv) > 2 else None)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)  # Rerun's exit handler would wait on a stream whose writer died
