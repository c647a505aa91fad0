"""Tests of :mod:`ftcontrol.io.shared_rows`: the layout holds every per-step array of a trace
(shapes and dtypes as :meth:`RunTrace.allocate` makes them) without overlap; rows written
through the simulating process's mapping are read back through another mapping of the same
anonymous file; the file grows for a longer run and keeps its views valid."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ftcontrol.io.shared_rows import RowBuffer, RowView, layout
from ftcontrol.sim.trace import RunTrace

pytestmark = pytest.mark.skipif(not hasattr(os, "memfd_create"), reason="no anonymous shared memory here")

NAMES = tuple(f"j{i}" for i in range(7))


@pytest.mark.parametrize("joints, capacity", [(1, 1), (3, 17), (7, 851), (56, 1000)])
def test_the_layout_holds_every_array_apart(joints: int, capacity: int) -> None:
    ref = RunTrace.allocate(tuple(f"j{i}" for i in range(joints)), capacity)
    fields, total = layout(joints, capacity)
    assert [f[0] for f in fields] == list(RunTrace.ARRAYS)
    spans = []
    for name, offset, shape, dtype, items in fields:
        a = getattr(ref, name)
        assert shape == a.shape and np.dtype(dtype) == a.dtype and items == a.size, name
        assert offset % 64 == 0
        spans.append((offset, offset + a.nbytes))
    for (a0, a1), (b0, _) in zip(spans, spans[1:]):
        assert a1 <= b0, "arrays overlap"
    assert spans[-1][1] <= total


def _random_rows(rng: np.random.Generator, capacity: int) -> RunTrace:
    tr = RunTrace.allocate(NAMES, capacity)
    for name in RunTrace.ARRAYS:
        a = getattr(tr, name)
        a[...] = rng.random(a.shape) > 0.5 if a.dtype == np.bool_ else rng.standard_normal(a.shape)
    return tr


def test_rows_written_in_one_mapping_are_read_in_the_other() -> None:
    buf = RowBuffer.create()
    assert buf is not None
    try:
        rng = np.random.default_rng(3)
        src = _random_rows(rng, 200)
        mine = buf.trace(NAMES, 200)
        assert mine is not None
        theirs = RowView(buf.fd).trace(NAMES, 200, buf.size)
        for start, stop in ((0, 70), (70, 71), (71, 200)):  # chunks, as a run sends them
            for name in RunTrace.ARRAYS:
                getattr(mine, name)[start:stop] = getattr(src, name)[start:stop]
            for name in RunTrace.ARRAYS:
                np.testing.assert_array_equal(getattr(theirs, name)[:stop], getattr(src, name)[:stop], err_msg=name)
        with pytest.raises(ValueError):  # the helper's side is read-only
            theirs.q[0, 0] = 1.0
        assert buf.trace(NAMES, 200) is mine, "the same run length reuses the views"
    finally:
        buf.close()


def test_a_longer_run_grows_the_file_and_the_other_side_remaps() -> None:
    buf = RowBuffer.create()
    assert buf is not None
    try:
        short = buf.trace(NAMES, 10)
        assert short is not None
        size = buf.size
        view = RowView(buf.fd)
        view.trace(NAMES, 10, size)
        long = buf.trace(NAMES, 5000)
        assert long is not None and buf.size > size == layout(7, 10)[1]
        assert os.fstat(buf.fd).st_size == buf.size == layout(7, 5000)[1]
        rng = np.random.default_rng(4)
        src = _random_rows(rng, 5000)
        for name in RunTrace.ARRAYS:
            getattr(long, name)[:] = getattr(src, name)
        theirs = view.trace(NAMES, 5000, buf.size)
        for name in RunTrace.ARRAYS:
            np.testing.assert_array_equal(getattr(theirs, name), getattr(src, name), err_msg=name)
        short.q[0, 0] = 7.0  # the older views stay valid (their map kept alive by them)
        assert short.q[0, 0] == 7.0
    finally:
        buf.close()


def test_no_shared_memory_means_the_pipe(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(os, "memfd_create")
    assert RowBuffer.create() is None
