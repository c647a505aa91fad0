"""The end-effector trace of a recording: a line strip that grows with the time cursor, in
segments, so that each row sends a strip of at most ``B`` points instead of the whole path.

Row ``j`` of the run belongs to segment ``k = j // B``; segment ``k`` starts at row
``s = max(k B - 1, 0)`` (the last row of the previous segment, so that the segments join)
and at row ``j`` holds the finite points ``[s, j]``. The strip is updated every
:data:`TRACE_STRIDE` rows (and at each segment's and chunk's last row): the viewer redraws
it at a fraction of the control rate, and the data sent shrinks as much. The data of the
run is ``O(T B / TRACE_STRIDE)`` instead of ``O(T^2)``.

``B`` is at least :data:`MIN_SEGMENT` rows: what a segment costs to send (an entity, its
style, its chunk in the file's index) is more than its data up to that length, so a run of
a few hundred steps is one to four segments.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["MIN_SEGMENT", "TRACE_STRIDE", "SegmentRows", "segment_length", "segment_rows"]

TRACE_STRIDE = 5
"""The end-effector trace is updated every this many control steps (20 Hz at 100 Hz)."""

MIN_SEGMENT = 256
"""The fewest rows of a segment (a 256-row segment sends at most 52 strips of up to 256 points)."""


def segment_length(expected_steps: int, chunk: int) -> int:
    """The segment length ``B`` (rows): ``sqrt(T)`` (at least :data:`MIN_SEGMENT`), rounded
    up to a whole number of chunks when the run is streamed in chunks of at most
    ``max(4 sqrt(T), 256)`` rows, so that each chunk extends a single segment (one entity to
    send per chunk)."""
    b0 = max(MIN_SEGMENT, int(math.ceil(math.sqrt(max(expected_steps, 1)))))
    streamed = 0 < chunk < expected_steps and chunk <= max(4 * b0, 256)
    return chunk * int(math.ceil(b0 / chunk)) if streamed else b0


class SegmentRows(NamedTuple):
    """The strips of one segment sent with a chunk."""

    segment: int  # k
    ends: NDArray[np.int64]  # the rows updating the strip (its times)
    points: NDArray[np.int64]  # rows of the points of every strip, end to end
    lengths: NDArray[np.int64]  # points of each strip


def segment_rows(finite: NDArray[np.bool_] | None, start: int, stop: int, B: int) -> Iterator[SegmentRows]:
    """The strips of rows ``[start, stop)``, by segment; ``finite`` (None: all) tells which
    rows' points are drawn."""
    rows = np.arange(start, stop)
    rows = rows[(rows % TRACE_STRIDE == 0) | (rows % B == B - 1) | (rows == stop - 1)]
    seg = rows // B
    for k in range(int(seg[0]), int(seg[-1]) + 1) if rows.size else ():
        ends = rows[seg == k]
        if not ends.size:
            continue
        base = max(k * B - 1, 0)
        # the rows' strips end to end: row i holds the points base..ends[i]
        span = ends - base + 1
        starts = np.zeros(span.size, dtype=np.int64)
        np.cumsum(span[:-1], out=starts[1:])
        idx = np.arange(int(span.sum())) - np.repeat(starts - base, span)
        if finite is None:
            yield SegmentRows(k, ends, idx, span)
        else:
            keep = finite[idx]
            yield SegmentRows(k, ends, idx[keep], np.add.reduceat(keep.astype(np.int64), starts))
