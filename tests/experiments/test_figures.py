"""Tests of :mod:`ftcontrol.experiments.figures` (Fig. 3 / Fig. 4 of Roberts & Maciejewski 1996)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from ftcontrol.experiments.figures import (
    CSV_NAME,
    FIG3_NAME,
    FIG4_NAME,
    planar3r_grid,
    planar3r_jacobian,
    planar3r_null_vector,
    write_figures,
)
from ftcontrol.core.measures import fault_tolerance, null_vector

INV_SQRT3 = 1.0 / math.sqrt(3.0)


def fk(t1: float, t2: float, t3: float) -> np.ndarray:
    a = np.cumsum([t1, t2, t3])
    return np.array([np.cos(a).sum(), np.sin(a).sum()])


def test_jacobian_is_fk_derivative() -> None:
    t = np.array([0.3, -1.1, 2.0])
    J = planar3r_jacobian(*t)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        assert np.allclose(J[:, i], (fk(*(t + e)) - fk(*(t - e))) / (2 * h), atol=1e-8)


def test_null_vector_matches_minors() -> None:
    rng = np.random.default_rng(0)
    for t1, t2, t3 in rng.uniform(-math.pi, math.pi, size=(20, 3)):
        assert np.allclose(planar3r_null_vector(t2, t3), null_vector(planar3r_jacobian(t1, t2, t3)), atol=1e-12)


def test_grid_max_on_optimal_lines() -> None:
    R = 181
    g = planar3r_grid(R)
    assert g.t2.shape == g.t3.shape == (R,)
    assert g.min_w.shape == g.min_r.shape == (R, R)
    assert np.all(np.isfinite(g.min_w)) and np.all(np.isfinite(g.min_r))
    step = 2 * math.pi / (R - 1)
    assert g.min_r.max() <= INV_SQRT3 + 1e-12
    assert g.min_r.max() == pytest.approx(INV_SQRT3, abs=1e-9)
    T2, T3 = np.meshgrid(g.t2, g.t3, indexing="ij")
    # where the maximum is attained (within grid resolution) we are on t2 + t3 = k pi
    near_max = g.min_r > INV_SQRT3 - 1e-9
    s = T2[near_max] + T3[near_max]
    assert np.all(np.abs(s - np.round(s / math.pi) * math.pi) < 1e-9)
    # and every non-singular grid point on those lines attains it
    on_line = (np.abs(np.sin(T2 + T3)) < 1e-12) & ~((np.abs(np.sin(T2)) < 1e-12) & (np.abs(np.sin(T3)) < 1e-12))
    assert on_line.sum() > R
    assert np.allclose(g.min_r[on_line], INV_SQRT3, atol=1e-9)
    # one grid step off the line the value has dropped below the maximum
    assert g.min_r[np.abs(T2 + T3 - step) < 1e-9].max() < INV_SQRT3
    # zero lines from Theorem 1: t3 = k pi (joint 1), t2 = +-pi (joint 2)
    assert np.allclose(g.min_r[:, np.isclose(np.abs(g.t3), math.pi) | np.isclose(g.t3, 0.0)], 0.0, atol=1e-9)
    assert np.allclose(g.min_r[np.isclose(np.abs(g.t2), math.pi), :], 0.0, atol=1e-9)
    # t2 = t3 = 2 pi / 3 lies on t2 + 2 t3 = 2 pi and 2 t2 + t3 = 2 pi: zero
    i = int(np.argmin(np.abs(g.t2 - 2 * math.pi / 3)))
    assert g.t2[i] == pytest.approx(2 * math.pi / 3, abs=1e-12)
    assert g.min_r[i, i] == pytest.approx(0.0, abs=1e-9)


def test_grid_matches_fault_tolerance() -> None:
    R = 121
    g = planar3r_grid(R)
    rng = np.random.default_rng(1)
    checked = 0
    for i, j in rng.integers(0, R, size=(300, 2)):
        t1 = float(rng.uniform(-math.pi, math.pi))
        ft = fault_tolerance(planar3r_jacobian(t1, g.t2[i], g.t3[j]))
        if ft.rank < 2:  # the singular points hold 0 (documented)
            assert g.min_r[i, j] == 0.0 and g.min_w[i, j] == 0.0
            continue
        assert g.min_r[i, j] == pytest.approx(ft.min_r, abs=1e-9)
        assert g.min_w[i, j] == pytest.approx(ft.min_w_reduced, abs=1e-9)
        checked += 1
    assert checked > 250
    # the singular grid points explicitly
    for t2 in (-math.pi, 0.0, math.pi):
        for t3 in (-math.pi, 0.0, math.pi):
            i, j = int(np.argmin(np.abs(g.t2 - t2))), int(np.argmin(np.abs(g.t3 - t3)))
            assert fault_tolerance(planar3r_jacobian(0.0, g.t2[i], g.t3[j])).rank == 1
            assert g.min_r[i, j] == 0.0 and g.min_w[i, j] == 0.0


def test_bad_resolution() -> None:
    with pytest.raises(ValueError):
        planar3r_grid(1)


def test_write_figures(tmp_path: Path) -> None:
    R = 41
    out = tmp_path / "nested" / "figs"
    paths = write_figures(out, resolution=R)
    assert [p.name for p in paths] == [FIG3_NAME, FIG4_NAME, CSV_NAME]
    for p in paths[:2]:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with paths[2].open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t2", "t3", "min_w", "min_r"]
    assert len(rows) == R * R + 1
    table = np.array(rows[1:], dtype=float)
    g = planar3r_grid(R)
    assert np.allclose(table[:, 2].reshape(R, R), g.min_w, atol=1e-9)
    assert np.allclose(table[:, 3].reshape(R, R), g.min_r, atol=1e-9)
    assert np.allclose(table[:R, 0], -math.pi) and np.allclose(table[:R, 1], g.t3)
