"""A per-process memo of built target paths and of their samples.

The cells of a campaign rebuild the same path (same spec, same start pose) and sample it
at the same control instants, thousands of times. :func:`memo_path` returns one shared
:class:`PathMemo` per ``(spec, start pose)``; its :meth:`PathMemo.sample` computes each
instant once. Samples are the path's own (a pure function of ``t``): memoised or not, a
run sees bit-identical targets. Callers must treat a sample's arrays as read-only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ftcontrol.memo import LRUCache
from ftcontrol.sim.path_specs import PathSpecBase
from ftcontrol.sim.trajectories import Path, PathSample

__all__ = ["PathMemo", "memo_path"]

MAX_PATHS = 32
"""Built paths kept per process (least recently used dropped first)."""

MAX_SAMPLES = 200_000
"""Samples kept per path (the memo is cleared when it grows past this)."""


class PathMemo:
    """A built path with memoised :meth:`sample` and :meth:`positions`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._samples: dict[float, PathSample] = {}
        self._positions: dict[int, NDArray[np.float64]] = {}

    def sample(self, t: float) -> PathSample:
        """``path.sample(t)``, computed once per distinct ``t`` (s)."""
        s = self._samples.get(t)
        if s is None:
            if len(self._samples) >= MAX_SAMPLES:
                self._samples.clear()
            s = self._samples[t] = self.path.sample(t)
        return s

    def positions(self, n: int = 200) -> NDArray[np.float64]:
        """``path.positions(n)`` ``(n, 3)`` (m), computed once per ``n``."""
        p = self._positions.get(n)
        if p is None:
            p = self._positions[n] = self.path.positions(n)
        return p


_MEMO: LRUCache[tuple[str, bytes, bytes], PathMemo] = LRUCache(MAX_PATHS)


def memo_path(spec: PathSpecBase, start_position: NDArray[np.float64], start_quat: NDArray[np.float64]) -> PathMemo:
    """The memo of ``spec.build(start_position, start_quat)`` (built on first use).

    Raises:
        ValueError: from the path's constructor (an invalid path; nothing is kept).
    """
    p0 = np.ascontiguousarray(start_position, dtype=np.float64)
    q0 = np.ascontiguousarray(start_quat, dtype=np.float64)
    key = (f"{type(spec).__qualname__}:{spec.model_dump_json()}", p0.tobytes(), q0.tobytes())
    return _MEMO.get_or_make(key, lambda: PathMemo(spec.build(p0, q0)))
