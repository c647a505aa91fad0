"""Columns for ``RecordingStream.send_columns`` built straight from numpy arrays, in memory
Arrow owns.

The SDK's own builders (``rr.Scalars.columns``, ``rr.Points3D.columns``,
``rr.Transform3D.columns``, ``rr.LineStrips3D.columns``, ``rr.TimeColumn``) cost far more
than the data, twice over:

* they validate and convert their arguments in Python on every call (a few hundred
  microseconds per entity and chunk);
* their Arrow arrays are zero-copy views of numpy arrays. Rerun's writer thread drops
  each chunk once it is written, and releasing a numpy-backed Arrow buffer takes the GIL:
  every chunk then makes the writer wait for the simulating thread to hand the GIL over
  (Python's switch interval, 5 ms), which slows both.

The functions here build the same Arrow arrays (same component descriptors, same Arrow
types, taken from the SDK once, same float32 / nanosecond conversions) in a few numpy and
pyarrow calls, copied into buffers allocated by Arrow (released without the GIL), as
``{descriptor: list array}`` components, and :func:`sender` hands them to the native call
``send_columns`` ends in. ``tests/io/test_recording_columns.py`` checks that each produces
exactly what the SDK's builder produces.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from functools import cache
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from numpy.typing import ArrayLike

from ftcontrol.memo import LRUCache

__all__ = ["Components", "Send", "StaticLog", "TimeIndex", "any_values", "batches_of", "many_scalars", "many_transforms3d",
           "owned_array", "points3d", "scalars", "sender", "static_batches", "static_logger", "strips3d", "text_log", "transforms3d"]


def owned_array(values: ArrayLike, dtype: Any, arrow_type: pa.DataType) -> pa.Array:
    """A flat Arrow array of ``values`` (cast to the numpy ``dtype``) in an Arrow-allocated
    buffer (no reference to a Python object)."""
    flat = np.asarray(values, dtype=dtype).reshape(-1)
    buf = pa.allocate_buffer(flat.nbytes)
    np.frombuffer(buf, dtype=flat.dtype)[:] = flat
    return pa.Array.from_buffers(arrow_type, flat.size, [None, buf])


_OFFSETS: LRUCache[tuple[int, int], pa.Array] = LRUCache(64)


def _offsets(rows: int, per_row: int) -> pa.Array:
    """The list offsets of ``rows`` lists of ``per_row`` items (the same every chunk: kept)."""
    return _OFFSETS.get_or_make(
        (rows, per_row), lambda: owned_array(np.arange(rows + 1, dtype=np.int32) * np.int32(per_row), np.int32, pa.int32()))


class _Column(rr.ComponentColumn):
    """A component column whose Arrow list array (one list per row) is already built."""

    def __init__(self, descriptor: Any, array: pa.Array) -> None:  # the base class would rebuild the array
        self.descriptor = descriptor
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


Components = dict[Any, pa.Array]
"""A chunk's component columns: descriptor -> Arrow list array (one list per row)."""

Send = Callable[[str, "TimeIndex", Components], None]
"""``send(entity, index, components)``: one chunk of columns at ``entity`` (see :func:`sender`)."""


def sender(rec: rr.RecordingStream) -> Send:
    """``rec.send_columns(entity, indexes=[index], columns=...)`` of ready components without
    the SDK's per-call Python argument handling: the native call that method ends in
    (``rerun_bindings.send_arrow_chunk``), or the method itself if this SDK has none."""
    try:
        from rerun_bindings import send_arrow_chunk

        native = rec.to_native()
    except (ImportError, AttributeError):  # pragma: no cover - another SDK layout
        return lambda entity, index, components: rec.send_columns(
            entity, indexes=[index], columns=[_Column(d, a) for d, a in components.items()])

    def send(entity: str, index: TimeIndex, components: Components) -> None:
        send_arrow_chunk(entity, timelines={index.timeline: index.array}, components=components, recording=native)

    return send


StaticLog = Callable[[str, list[Any]], None]
"""``log(entity, batches)``: static component batches at ``entity`` (see :func:`static_logger`)."""


def static_logger(rec: rr.RecordingStream) -> StaticLog:
    """``rec.log(entity, batches, static=True)`` of ready batches (:func:`static_batches`)
    without the SDK's per-call Python handling: the native call ``log`` ends in
    (``rerun_bindings.log_arrow_msg``), or ``log`` itself if this SDK has none."""
    try:
        from rerun_bindings import log_arrow_msg

        native = rec.to_native()
    except (ImportError, AttributeError):  # pragma: no cover - another SDK layout
        return lambda entity, batches: rec.log(entity, batches, static=True)

    def log(entity: str, batches: list[Any]) -> None:
        components = {b.component_descriptor(): b.as_arrow_array() for b in batches}
        log_arrow_msg(entity, components=components, static_=True, recording=native)

    return log


class TimeIndex:
    """A duration index column (seconds), converted once and shared by every entity of a
    chunk (what ``rr.TimeColumn(timeline, duration=seconds)`` builds)."""

    __slots__ = ("array", "timeline")

    def __init__(self, timeline: str, seconds: ArrayLike) -> None:
        self.timeline = timeline
        s = np.asarray(seconds, dtype=np.float64).reshape(-1)
        self.array = owned_array((s * 1e9).astype("timedelta64[ns]").view(np.int64), np.int64, pa.duration("ns"))

    def timeline_name(self) -> str:
        return self.timeline

    def as_arrow_array(self) -> pa.Array:
        return self.array

    def __len__(self) -> int:
        return len(self.array)


@cache
def _types() -> dict[str, pa.DataType]:
    """The Arrow value types the SDK uses for each component (from a one-row sample)."""
    one = np.zeros((1, 3))

    def value_type(cols: Any, i: int = 0) -> pa.DataType:
        return list(cols)[i].as_arrow_array().type.value_type

    tf = rr.Transform3D.columns(translation=one, quaternion=np.array([[0.0, 0.0, 0.0, 1.0]]))
    return {
        "vec3": value_type(rr.Points3D.columns(positions=one)),
        "translation": value_type(tf, 0),
        "quat": value_type(tf, 1),
        "strip": value_type(rr.LineStrips3D.columns(strips=[one])),
    }


@cache
def _descriptors() -> dict[str, Any]:
    return {
        "scalars": rr.Scalars.descriptor_scalars(),
        "positions": rr.Points3D.descriptor_positions(),
        "translation": rr.Transform3D.descriptor_translation(),
        "quaternion": rr.Transform3D.descriptor_quaternion(),
        "strips": rr.LineStrips3D.descriptor_strips(),
    }


def _fixed(values: ArrayLike, dtype: pa.DataType) -> pa.Array:
    """float32 fixed-size lists (points, quaternions) of the rows of ``values``."""
    return pa.FixedSizeListArray.from_arrays(owned_array(values, np.float32, pa.float32()), type=dtype)


def _lists(values: pa.Array, rows: int, per_row: int = 1) -> pa.Array:
    return pa.ListArray.from_arrays(_offsets(rows, per_row), values)


def scalars(values: ArrayLike) -> Components:
    """``Scalars`` column: one value per row for ``(T,)``, ``k`` values per row (one per
    series) for ``(T, k)``; float64, NaN kept."""
    return many_scalars([values])[0]


def many_scalars(blocks: list[ArrayLike]) -> list[Components]:
    """:func:`scalars` of several entities with the same rows at once: one buffer for all,
    one list array per number of series, each entity's column a slice of it."""
    arrays = [np.asarray(b, dtype=np.float64) for b in blocks]
    rows = arrays[0].shape[0]
    widths = [1 if a.ndim == 1 else a.shape[1] for a in arrays]
    order = sorted(range(len(arrays)), key=lambda i: widths[i])  # grouped by width
    sizes = [rows * widths[i] for i in order]
    ends = np.cumsum([0, *sizes])
    buf = pa.allocate_buffer(int(ends[-1]) * 8)
    flat = np.frombuffer(buf, dtype=np.float64)
    for i, lo, hi in zip(order, ends[:-1], ends[1:]):
        flat[lo:hi] = arrays[i].reshape(-1)
    values = pa.Array.from_buffers(pa.float64(), int(ends[-1]), [None, buf])
    desc = _descriptors()["scalars"]
    out: list[Components] = [{} for _ in arrays]
    pos = 0
    while pos < len(order):
        w = widths[order[pos]]
        group = [i for i in order[pos:] if widths[i] == w]
        lo = int(ends[pos])
        lists = _lists(values.slice(lo, len(group) * rows * w), len(group) * rows, w)
        for j, i in enumerate(group):
            out[i] = {desc: lists.slice(j * rows, rows)}
        pos += len(group)
    return out


def points3d(positions: ArrayLike) -> Components:
    """``Points3D`` positions column: one point per row (``(T, 3)``, float32)."""
    p = np.asarray(positions)
    return {_descriptors()["positions"]: _lists(_fixed(p, _types()["vec3"]), p.shape[0])}


def transforms3d(translation: ArrayLike, quaternion_xyzw: ArrayLike) -> Components:
    """``Transform3D`` columns: translation ``(T, 3)`` and quaternion ``(T, 4)`` (xyzw)."""
    return many_transforms3d(np.asarray(translation)[None], np.asarray(quaternion_xyzw)[None])[0]


def many_transforms3d(translations: ArrayLike, quaternions_xyzw: ArrayLike) -> list[Components]:
    """:func:`transforms3d` of ``m`` entities at once (``(m, T, 3)`` and ``(m, T, 4)``): one
    list array per component for all of them, each entity's column a slice of it."""
    tr, qu = np.asarray(translations), np.asarray(quaternions_xyzw)
    m, rows = tr.shape[0], tr.shape[1]
    types, desc = _types(), _descriptors()
    all_tr = _lists(_fixed(tr, types["translation"]), m * rows)
    all_qu = _lists(_fixed(qu, types["quat"]), m * rows)
    d_tr, d_qu = desc["translation"], desc["quaternion"]
    return [{d_tr: all_tr.slice(i * rows, rows), d_qu: all_qu.slice(i * rows, rows)} for i in range(m)]


def strips3d(points: ArrayLike, lengths: ArrayLike) -> Components:
    """``LineStrips3D`` strips column: one strip per row, the rows' strips concatenated in
    ``points`` (``(P, 3)``), row ``i`` holding the next ``lengths[i]`` points."""
    n = np.asarray(lengths, dtype=np.int32).reshape(-1)
    strip_offsets = np.zeros(n.size + 1, dtype=np.int32)
    np.cumsum(n, out=strip_offsets[1:])
    types = _types()
    strips = pa.ListArray.from_arrays(owned_array(strip_offsets, np.int32, pa.int32()), _fixed(points, types["vec3"]),
                                      type=types["strip"])
    return {_descriptors()["strips"]: _lists(strips, n.size)}


def text_log(texts: list[str], levels: list[str]) -> Components:
    """``TextLog`` columns: one text and its level (``"WARN"``, ``"ERROR"``, ...) per row."""
    n = len(texts)
    return {rr.TextLog.descriptor_text(): _lists(pa.array(texts, pa.string()), n),
            rr.TextLog.descriptor_level(): _lists(pa.array(levels, pa.string()), n)}


_STATIC: LRUCache[Hashable, list[Any]] = LRUCache(256)


def static_batches(key: Hashable, make: Callable[[], Any]) -> list[Any]:
    """The component batches of the archetype ``make()`` (a style: colours, radii, series
    names), built once per ``key`` and kept here: re-logging them costs no Python
    conversion, and as this cache holds their arrays, Rerun's writer thread never frees a
    numpy-backed buffer (which would take the GIL)."""
    def build() -> list[Any]:
        batches = list(make().as_component_batches())
        for b in batches:
            b.as_arrow_array()  # built now, kept with the batch
        return batches

    return _STATIC.get_or_make(key, build)


class _Batch:
    """A described component batch whose Arrow array is built (what a static log takes)."""

    __slots__ = ("array", "descriptor")

    def __init__(self, descriptor: Any, array: pa.Array) -> None:
        self.descriptor, self.array = descriptor, array

    def component_descriptor(self) -> Any:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


def batches_of(components: Components) -> list[Any]:
    """Components as the batches a static log takes (:func:`static_logger`): the columns of
    one row (``points3d``, ``transforms3d``, ``strips3d`` of one row) logged statically."""
    return [_Batch(d, a.flatten()) for d, a in components.items()]


_ANY_TYPES: dict[type, tuple[pa.DataType, Any]] = {  # Arrow type, a sample value
    bool: (pa.bool_(), True), int: (pa.int64(), 1), float: (pa.float64(), 1.0), str: (pa.string(), "x")}
_ANY_SAMPLES: dict[str, Any] = {k.__name__: v for k, (_, v) in _ANY_TYPES.items()}


@cache
def _any_descriptor(name: str, kind: str) -> Any:
    """The descriptor ``rr.AnyValues`` gives a value ``name`` of the Python type named ``kind``."""
    (batch,) = rr.AnyValues(**{name: _ANY_SAMPLES[kind]}).as_component_batches()
    return batch.component_descriptor()


def any_values(**values: bool | int | float | str) -> list[Any]:
    """The component batches of ``rr.AnyValues(**values)`` (one value each: bool, int,
    float or str), without the SDK's per-value type inference: the descriptors are taken
    from the SDK once per name and type, the one-element arrays built by Arrow."""
    out: list[Any] = []
    for name, v in values.items():
        kind = type(v)
        if kind not in _ANY_TYPES:
            raise TypeError(f"{name}: {kind.__name__} is not one of bool, int, float, str")
        out.append(_Batch(_any_descriptor(name, kind.__name__), pa.array([v], type=_ANY_TYPES[kind][0])))
    return out
