"""Read a written run recording back with the Rerun SDK's chunk reader
(:class:`rerun.chunk.RrdReader`): scalar series and text-log entries."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rerun.chunk import RrdReader

from ftcontrol.io.blueprint import TIMELINE

__all__ = ["TextLogEntry", "read_series", "read_text_log", "read_text_log_entries"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TextLogEntry:
    """One text log entry read back from a recording.

    Attributes:
        time: ``sim_time`` of the entry (s).
        level: log level (``"WARN"``, ``"ERROR"``, ...).
        text: the message.
        entity: entity path it was logged at (without the leading ``/``).
    """

    time: float
    level: str
    text: str
    entity: str


def _entity_filter(entity: str) -> str:
    return "/" + entity.strip("/")


def _duration_seconds(values: Any) -> FloatArray:
    """Seconds of an Arrow ``duration[ns]`` column."""
    import pyarrow as pa

    arr = values.cast(pa.int64()) if hasattr(values, "cast") else pa.array(values).cast(pa.int64())
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=np.float64) * 1e-9


def read_series(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Read back a scalar series written by :func:`write_recording`.

    Args:
        path: the ``.rrd`` file.
        entity: entity path, e.g. ``"measures/w"`` or ``"joints/q/j1"``.

    Returns:
        ``(times, values)``: ``sim_time`` in seconds and the scalar values (float64, NaN
        preserved), sorted by time.

    Raises:
        KeyError: the file holds no scalars at ``entity`` on ``sim_time``.
    """
    times: list[FloatArray] = []
    values: list[FloatArray] = []
    stream = RrdReader(Path(path)).stream().filter(content=_entity_filter(entity), is_static=False)
    for chunk in stream:
        batch = chunk.to_record_batch()
        schema_names = batch.schema.names
        if TIMELINE not in schema_names or "Scalars:scalars" not in schema_names:
            continue
        col = batch.column("Scalars:scalars")
        valid = np.asarray(col.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
        flat = col.flatten().to_numpy(zero_copy_only=False)
        lengths = np.asarray(col.value_lengths().fill_null(0).to_numpy(zero_copy_only=False))
        if not np.all(lengths[valid] == 1):
            raise ValueError(f"{entity}: expected one scalar per row")
        tt = _duration_seconds(batch.column(TIMELINE))
        times.append(tt[valid])
        values.append(np.asarray(flat, dtype=np.float64))
    if not times:
        raise KeyError(f"no scalar series at {entity!r} on timeline {TIMELINE!r} in {path}")
    t_all = np.concatenate(times)
    v_all = np.concatenate(values)
    order = np.argsort(t_all, kind="stable")
    return t_all[order], v_all[order]


def read_text_log_entries(path: Path, entity: str = "events") -> list[TextLogEntry]:
    """All text log entries at ``entity`` (default ``events``, ``"**"`` for any), by time."""
    content = "/**" if entity == "**" else _entity_filter(entity)
    out: list[TextLogEntry] = []
    for chunk in RrdReader(Path(path)).stream().filter(content=content):
        batch = chunk.to_record_batch()
        if "TextLog:text" not in batch.schema.names:
            continue
        texts = batch.column("TextLog:text").to_pylist()
        levels = batch.column("TextLog:level").to_pylist() if "TextLog:level" in batch.schema.names else [None] * len(texts)
        tt = _duration_seconds(batch.column(TIMELINE)) if TIMELINE in batch.schema.names else np.full(len(texts), np.nan)
        for time, text, level in zip(tt, texts, levels):
            if not text:
                continue
            lvl = level[0] if level else "INFO"
            out.append(TextLogEntry(float(time), str(lvl), str(text[0]), chunk.entity_path.lstrip("/")))
    out.sort(key=lambda e: (e.time, e.text))
    return out


def read_text_log(path: Path) -> list[str]:
    """The messages of the ``events`` text log, in time order."""
    return [e.text for e in read_text_log_entries(path)]
