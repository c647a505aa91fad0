"""The per-process cache helpers: least-recently-used eviction, nothing kept from a failed
make, and a file stamp that follows edits."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ftcontrol.memo import LRUCache, file_stamp


def test_lru_keeps_the_most_recently_used() -> None:
    made: list[str] = []
    c: LRUCache[str, str] = LRUCache(2)

    def make(k: str) -> str:
        made.append(k)
        return k.upper()

    assert c.get_or_make("a", lambda: make("a")) == "A"
    assert c.get_or_make("b", lambda: make("b")) == "B"
    assert c.get_or_make("a", lambda: make("a")) == "A"  # a hit: not made again, now the newest
    c.get_or_make("c", lambda: make("c"))  # evicts b, the least recently used
    assert len(c) == 2 and made == ["a", "b", "c"]
    c.get_or_make("a", lambda: make("a"))
    c.get_or_make("b", lambda: make("b"))
    assert made == ["a", "b", "c", "b"]


def test_failed_make_keeps_nothing() -> None:
    c: LRUCache[int, int] = LRUCache(3)
    with pytest.raises(RuntimeError):
        c.get_or_make(1, lambda: (_ for _ in ()).throw(RuntimeError("no")))
    assert len(c) == 0 and c.get_or_make(1, lambda: 7) == 7
    with pytest.raises(ValueError):
        LRUCache(0)


def test_file_stamp_follows_edits(tmp_path: Path) -> None:
    f = tmp_path / "m.xml"
    f.write_text("<mujoco/>")
    a = file_stamp(f)
    assert a == file_stamp(tmp_path / "." / "m.xml")  # resolved path
    f.write_text("<mujoco model='x'/>")
    os.utime(f, ns=(a[2] + 10**9, a[2] + 10**9))
    assert file_stamp(f) != a
    with pytest.raises(OSError):
        file_stamp(tmp_path / "missing.xml")
