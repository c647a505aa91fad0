"""The blueprint sent with a recording, and its 3D camera re-framed as the run goes on.

:class:`BlueprintSender` sends the layout of :func:`ftcontrol.io.blueprint.make_blueprint`
once, with the camera framed on what is known then (the first chunk), and at the end
points the camera at the whole run: that adds an ``EyeControls3D`` to the same blueprint
(at a later blueprint time) instead of sending a second whole blueprint, which would cost
far more to build and to close the file with.

The layout without a camera is the same for every run: it is built once per process (and
orientation task or not), saved (to a file in memory), and its chunks read back with the SDK's reader; each
recording's blueprint is those chunks plus its camera. This goes through the SDK's
blueprint stream (``rerun_bindings.new_blueprint`` and ``send_blueprint``, what
``rr.send_blueprint`` is built on); with an SDK without them every call sends a whole
blueprint with the public ``RecordingStream.send_blueprint``.
"""

from __future__ import annotations

from typing import Any

import rerun as rr
from rerun.chunk import Chunk, RrdReader

from ftcontrol.io.blueprint import Framing, eye_controls, make_blueprint, spatial3d_view
from ftcontrol.io.rerun_cache import scratch_file

__all__ = ["BlueprintSender", "layout_chunks"]

_LAYOUTS: dict[tuple[str, bool], tuple[tuple[Chunk, ...], str]] = {}


def layout_chunks(application_id: str, has_orientation: bool) -> tuple[tuple[Chunk, ...], str]:
    """The chunks of the blueprint without a camera (built once per process) and the blueprint
    path of its 3D view (where its ``EyeControls3D`` goes)."""
    key = (application_id, has_orientation)
    found = _LAYOUTS.get(key)
    if found is None:
        blueprint = make_blueprint(has_orientation=has_orientation)
        view = spatial3d_view(blueprint)
        assert view is not None
        with scratch_file("layout.rbl") as path:  # in memory: nothing written to disk
            blueprint.save(application_id, str(path))
            reader = RrdReader(path)
            chunks = tuple(reader.stream(store=reader.blueprints()[0]))
        found = _LAYOUTS[key] = (chunks, view.blueprint_path())
    return found


class BlueprintSender:
    """Sends a recording's blueprint (:meth:`send`), then re-frames its 3D camera (:meth:`reframe`)."""

    def __init__(self, rec: rr.RecordingStream, application_id: str, *, has_orientation: bool) -> None:
        self.rec, self.application_id, self.has_orientation = rec, application_id, has_orientation
        self._stream: rr.RecordingStream | None = None
        self._eye_path = ""
        self._time = 0
        self._framing: Framing | None = None
        self.sent = False

    def send(self, framing: Framing | None) -> None:
        """The whole blueprint, its 3D camera on ``framing`` (None: Rerun's default)."""
        self.sent, self._framing = True, framing
        try:
            stream = self._blueprint_stream()
            chunks, view_path = layout_chunks(self.application_id, self.has_orientation)
            rr.send_chunks(chunks, recording=stream)
            self._stream, self._eye_path, self._time = stream, f"{view_path}/EyeControls3D", 0
        except (ImportError, AttributeError, TypeError):  # not this SDK's internals: the public call
            self._stream = None
            self.rec.send_blueprint(make_blueprint(has_orientation=self.has_orientation, framing=framing),
                                    make_active=True, make_default=True)
            return
        self._camera(framing)

    def reframe(self, framing: Framing | None) -> None:
        """Point the 3D camera at ``framing`` (None, or the framing it has: keep it), or
        :meth:`send` the blueprint if it was not sent yet."""
        if framing is not None and framing == self._framing and self.sent:
            return  # the same camera: nothing to send (a run sent in one chunk)
        if not self.sent or (self._stream is None and framing is not None):
            self.send(framing)
        elif framing is not None:
            self._time += 1
            self._framing = framing
            self._camera(framing)

    def close(self) -> None:
        """Drop the blueprint stream (after the last :meth:`reframe`), disconnected first: its
        memory sink refers to the stream, which would then never be freed (Rerun 0.41)."""
        stream, self._stream = self._stream, None
        if stream is not None:
            stream.disconnect()

    def _camera(self, framing: Framing | None) -> None:
        """Add the camera (if any) to the blueprint and send what the blueprint got since the
        last time, making it the active one."""
        import rerun_bindings

        stream = self._stream
        assert stream is not None
        eye = eye_controls(framing)
        if eye is not None:
            stream.set_time("blueprint", sequence=self._time)
            stream.log(self._eye_path, eye)
        rerun_bindings.send_blueprint(stream.memory_recording().storage, True, True, recording=self.rec.to_native())

    def _blueprint_stream(self) -> Any:
        import rerun_bindings
        from rerun.recording_stream import RecordingStream

        return RecordingStream._from_native(rerun_bindings.new_blueprint(
            application_id=self.application_id, make_default=False, make_thread_default=False, default_enabled=True))
