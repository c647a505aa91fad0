"""A run's trace rows handed to the recording helper through shared memory, not the pipe.

Sending a chunk of rows through :mod:`ftcontrol.io.recorder`'s pipe pickles every per-step
array of the chunk (about 0.4 kB a step for the iiwa), writes it to the socket, and the
helper unpickles and copies it again: about 0.5 ms of the simulating process's time per
chunk, and as much of the helper's before it can start on the chunk, including the run's
last one, which the run waits for. With a :class:`RowBuffer` the simulating process copies
the chunk's rows into memory the helper maps too (a memcpy) and sends only ``(start,
stop)``.

The memory is an anonymous file (``memfd_create``, Linux): no name in any file system, so
nothing is left anywhere when either process dies, and it is freed once both have closed
it. The helper gets the descriptor when it is started. Elsewhere (no ``memfd_create``) or
when the memory cannot be had, :meth:`RowBuffer.create` gives None and rows go through the
pipe as before.

Layout (:func:`layout`): each array of :attr:`RunTrace.ARRAYS <ftcontrol.sim.trace.RunTrace.ARRAYS>`
in turn, ``capacity`` rows of its dtype and row shape, each starting at a multiple of 64
bytes. Rows, once sent, are never written again in that run, and a run writes the memory
only after the helper has answered the previous run's ``finish``: the two processes never
touch the same rows at once.
"""

from __future__ import annotations

import mmap
import os
from functools import lru_cache
from typing import Any

import numpy as np

from ftcontrol.sim.trace import RunTrace

__all__ = ["RowBuffer", "RowView", "layout", "shared_trace"]

_ALIGN = 64

Layout = tuple[tuple[tuple[str, int, tuple[int, ...], str, int], ...], int]
"""``((name, offset, shape, dtype, items) per array, total bytes)``."""


@lru_cache(maxsize=64)
def layout(joints: int, capacity: int) -> Layout:
    """Where each per-step array of a trace of ``joints`` joints and ``capacity`` rows lies
    in the shared memory (offsets in bytes), and the bytes it takes in all."""
    proto = RunTrace.allocate(tuple(f"j{i}" for i in range(joints)), 0)
    out, offset = [], 0
    for name in RunTrace.ARRAYS:
        a = getattr(proto, name)
        shape = (capacity, *a.shape[1:])
        items = int(np.prod(shape, dtype=np.int64))
        out.append((name, offset, shape, a.dtype.str, items))
        offset += -(-items * a.dtype.itemsize // _ALIGN) * _ALIGN
    return tuple(out), max(offset, _ALIGN)


def shared_trace(buffer: Any, joint_names: tuple[str, ...], capacity: int) -> RunTrace:
    """A trace whose arrays are views of ``buffer`` laid out by :func:`layout` (read-only if
    the buffer is)."""
    fields, _ = layout(len(joint_names), capacity)
    arrays: dict[str, Any] = {name: np.frombuffer(buffer, dtype=np.dtype(dtype), count=items, offset=offset).reshape(shape)
                              for name, offset, shape, dtype, items in fields}
    return RunTrace(tuple(joint_names), **arrays)


class RowBuffer:
    """The simulating process's end: an anonymous shared file, grown as runs need (never
    shrunk), and its mapping here. ``fd`` is what the helper is given."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.size = 0
        self._map: mmap.mmap | None = None
        self._last: tuple[tuple[str, ...], int, RunTrace] | None = None  # the last run's views, reused

    @classmethod
    def create(cls) -> RowBuffer | None:
        """A new buffer, or None where there is no anonymous shared memory to be had."""
        make = getattr(os, "memfd_create", None)
        if make is None:
            return None
        try:
            return cls(make("ftcontrol-rows", getattr(os, "MFD_CLOEXEC", 1)))
        except OSError:
            return None

    def trace(self, joint_names: tuple[str, ...], capacity: int) -> RunTrace | None:
        """A trace of ``capacity`` rows in the shared memory, or None if the memory cannot be
        grown to hold it (the rows then go through the pipe). Its rows hold what an earlier
        run left until written: only the rows sent are ever read."""
        names = tuple(joint_names)
        if self._last is not None and self._last[:2] == (names, capacity):
            return self._last[2]
        _, size = layout(len(names), capacity)
        if size > self.size or self._map is None:
            try:
                if size > self.size:
                    os.ftruncate(self.fd, size)
                self._map = mmap.mmap(self.fd, max(size, self.size))  # views of an older map keep it alive
            except (OSError, ValueError):
                return None
            self.size = max(size, self.size)
        tr = shared_trace(self._map, names, capacity)
        self._last = (names, capacity, tr)
        return tr

    def close(self) -> None:
        """Close this process's descriptor (the mapping goes with the last view of it)."""
        self._map = self._last = None
        try:
            os.close(self.fd)
        except OSError:
            pass


class RowView:
    """The helper's end: the same file mapped read-only, re-mapped when a run needs more."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._map: mmap.mmap | None = None
        self._size = 0

    def trace(self, joint_names: tuple[str, ...], capacity: int, size: int) -> RunTrace:
        """The run's trace as the simulating process laid it out (``size``: the file's bytes now)."""
        if self._map is None or size > self._size:
            self._map, self._size = mmap.mmap(self.fd, size, access=mmap.ACCESS_READ), size
        return shared_trace(self._map, joint_names, capacity)
