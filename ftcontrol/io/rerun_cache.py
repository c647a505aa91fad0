"""Static recording content built once per process and re-sent as ready chunks.

Some of a recording's content is the same for every run of a model: the arm's geometry
(meshes, primitives, textures). Logging it goes through the SDK's Python archetypes, and
its Arrow arrays are views of numpy arrays whose release, once Rerun's writer thread has
written them, takes the GIL. :func:`recorded_chunks` logs such content once into a
throwaway recording file (in memory: :func:`scratch_file`) and reads it back with the SDK's
reader: the chunks then live in
memory Rerun owns, and :func:`rerun.send_chunks` sends them to each new recording in one
call (they take that recording's identity). :func:`static_per_entity` folds what was
logged for each entity into one static chunk: a recording's cost (to write, to index in
the file's footer) grows with its number of chunks. :class:`ChunkCache` keeps the last few, by a
key that identifies the content (:func:`array_digest` of everything it is built from).
:func:`static_chunk` makes the static chunk of a style (component batches that are the same
for every run: colours, radii, series names) once per entity and style, so that a
recording's styles go out in one :func:`rerun.send_chunks` call instead of one log each.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk, RrdReader

from ftcontrol.memo import LRUCache

_METADATA_KEYS = (("archetype", b"rerun:archetype"), ("component_type", b"rerun:component_type"))

__all__ = ["ChunkCache", "array_digest", "recorded_chunks", "scratch_file", "static_chunk", "static_per_entity"]


def array_digest(parts: Iterable[Any]) -> bytes:
    """SHA-256 of ``parts`` (numpy arrays, bytes, str, numbers), each with its shape and type."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, (bytes, bytearray, memoryview)):
            h.update(b"b%d:" % len(p))
            h.update(p)
        elif isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(f"a{a.dtype.str}{a.shape}:".encode())
            h.update(a.view(np.uint8).reshape(-1).data if a.size else b"")
        else:
            h.update(f"v{type(p).__name__}{p!r}:".encode())
    return h.digest()


def static_per_entity(chunks: Iterable[Chunk]) -> tuple[Chunk, ...]:
    """One static chunk per entity holding every component ``chunks`` give it (each chunk
    one row: static, or temporal at one time), in order of first appearance; a later chunk's
    value of a component replaces an earlier one's, as for static data."""
    by_entity: dict[str, dict[str, tuple[pa.Field, pa.Array]]] = {}
    for chunk in chunks:
        if chunk.num_rows != 1:
            raise ValueError(f"{chunk.entity_path}: {chunk.num_rows} rows, expected one")
        batch = chunk.to_record_batch()
        columns = by_entity.setdefault(chunk.entity_path, {})
        for field, array in zip(batch.schema, batch.columns):
            if (field.metadata or {}).get(b"rerun:kind") == b"data":
                columns[field.name] = (field, array)
    out: list[Chunk] = []
    for entity, columns in by_entity.items():
        fields = [f for f, _ in columns.values()]
        batch = pa.RecordBatch.from_arrays([a for _, a in columns.values()], schema=pa.schema(fields))
        out += Chunk.from_record_batch(batch, index=None, entity_path=entity)
    return tuple(out)


@contextlib.contextmanager
def scratch_file(name: str) -> Iterator[Path]:
    """A path to write a throwaway ``.rrd`` to and read it back from: an anonymous file in
    memory (``memfd_create``, Linux), so that nothing is written to any disk, let alone
    outside the user's output folder; elsewhere a file in a temporary folder, removed."""
    if hasattr(os, "memfd_create") and os.path.isdir("/proc/self/fd"):
        fd = os.memfd_create(f"ftcontrol-{name}")
        try:
            yield Path(f"/proc/self/fd/{fd}")
        finally:
            os.close(fd)
    else:  # pragma: no cover - not Linux
        with tempfile.TemporaryDirectory(prefix="ftcontrol-") as tmp:
            yield Path(tmp) / name


def recorded_chunks(log: Callable[[rr.RecordingStream], None]) -> tuple[Chunk, ...]:
    """The chunks ``log(stream)`` writes to a recording (no ``log_tick``/``log_time``
    timelines, recording properties left out), read back from a :func:`scratch_file`."""
    with scratch_file("static.rrd") as path:
        stream = rr.RecordingStream("ftcontrol-static")
        stream.set_log_tick_enabled(False)
        stream.set_log_time_enabled(False)
        stream.set_sinks(rr.FileSink(str(path)))
        try:
            log(stream)
        finally:
            stream.disconnect()
        return tuple(c for c in RrdReader(path).stream() if not c.entity_path.startswith("/__properties"))


class ChunkCache(LRUCache[bytes, tuple[Chunk, ...]]):
    """The chunks of the last ``size`` contents built (least recently used dropped)."""

    def __init__(self, size: int = 4) -> None:
        super().__init__(size)

    def get(self, key: bytes, log: Callable[[rr.RecordingStream], None], *, static: bool = False) -> tuple[Chunk, ...]:
        """The chunks of ``key``, built with :func:`recorded_chunks` of ``log`` if missing
        (and made :func:`static_per_entity` if ``static``)."""
        def build() -> tuple[Chunk, ...]:
            chunks = recorded_chunks(log)
            return static_per_entity(chunks) if static else chunks

        return self.get_or_make(key, build)


_STATIC_CHUNKS: LRUCache[tuple[str, Any], Chunk] = LRUCache(512)


def _static_chunk_of(entity: str, batches: list[Any]) -> Chunk:
    """The one-row static chunk of ``batches`` (described component batches) at ``entity``:
    what ``rr.log(entity, batches, static=True)`` writes (the same columns and metadata)."""
    fields, arrays = [], []
    for b in batches:
        desc, values = b.component_descriptor(), b.as_arrow_array()
        meta = {b"rerun:kind": b"data", b"rerun:component": desc.component.encode()}
        meta.update({k: str(getattr(desc, a)).encode() for a, k in _METADATA_KEYS if getattr(desc, a, None)})
        column = pa.ListArray.from_arrays(pa.array([0, len(values)], pa.int32()), values)
        fields.append(pa.field(desc.component, column.type, metadata=meta))
        arrays.append(column)
    (chunk,) = Chunk.from_record_batch(pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields)), index=None,
                                       entity_path=entity)
    return chunk


def static_chunk(entity: str, key: Any, batches: Callable[[], list[Any]]) -> Chunk:
    """The static chunk of the style ``batches()`` at ``entity``, built once per
    ``(entity, key)`` in this process (the last 512 kept)."""
    return _STATIC_CHUNKS.get_or_make((entity, key), lambda: _static_chunk_of(entity, batches()))
