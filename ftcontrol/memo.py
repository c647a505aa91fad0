"""Per-process memoisation shared by the package's caches: a bounded least-recently-used
map (:class:`LRUCache`) and the stamp of a file that a cache key must follow
(:func:`file_stamp`)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Generic, TypeVar

__all__ = ["LRUCache", "file_stamp"]

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRUCache(Generic[K, V]):
    """At most ``size`` values by key; the least recently used is dropped first."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.size = size
        self._items: OrderedDict[K, V] = OrderedDict()

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        """The value of ``key``, made with ``make()`` and kept if missing (an exception from
        ``make`` keeps nothing)."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        value = self._items[key] = make()
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        return value

    def clear(self) -> None:
        """Forget every value."""
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)


def file_stamp(path: Path) -> tuple[str, int, int]:
    """``(resolved path, size, modification time in ns)`` of a file, for a cache key that
    must change when the file is edited.

    Raises:
        OSError: the file cannot be read.
    """
    st = path.stat()
    return (str(path.resolve()), st.st_size, st.st_mtime_ns)
