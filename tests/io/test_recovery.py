"""Post-recovery windows and the lock transient, against hand-built error traces."""

from __future__ import annotations

import numpy as np

from ftcontrol.io.recovery import lock_transient, post_recovery_mask, within_tolerance

T = np.round(np.arange(0.0, 5.0, 0.01), 10)


def test_post_recovery_excludes_each_window_from_detection() -> None:
    m = post_recovery_mask(T, [(1.0, 1.2), (3.0, 3.0)], 0.5)
    assert not m[T < 1.0].any()  # before the first failure
    assert not m[(T >= 1.0) & (T < 1.7)].any()  # failure 1 until detection + W
    assert m[(T >= 1.7) & (T < 3.0)].all()
    assert not m[(T >= 3.0) & (T < 3.5)].any()
    assert m[T >= 3.5].all()
    assert not post_recovery_mask(T, [], 0.5).any()


def test_transient_peak_and_recovery_time() -> None:
    pos = np.full(T.shape, 1e-4)
    spike = (T >= 2.0) & (T < 2.3)
    pos[spike] = 0.02  # a 20 mm jolt for 0.3 s after the lock at 2 s
    ori = np.full(T.shape, np.nan)
    lt = lock_transient(T, pos, ori, [(2.0, 2.0)], 0.5, 0.005, None)
    assert lt is not None
    assert lt.peak_position == 0.02 and lt.peak_orientation is None
    assert abs(lt.recovery_time - 0.3) < 1e-9  # first step back inside is t = 2.30
    post = post_recovery_mask(T, [(2.0, 2.0)], 0.5)
    assert within_tolerance(pos[post], ori[post], 0.005, None).all()  # recovered


def test_never_recovered_and_never_left() -> None:
    pos = np.where(T >= 2.0, 0.01, 1e-4)
    assert lock_transient(T, pos, np.zeros_like(T), [(2.0, 2.0)], 0.5, 0.005, 0.05).recovery_time is None
    calm = np.full(T.shape, 1e-4)
    lt = lock_transient(T, calm, np.zeros_like(T), [(2.0, 2.0)], 0.5, 0.005, 0.05)
    assert lt.recovery_time == 0.0 and lt.peak_orientation == 0.0
    assert lock_transient(T, calm, calm, [], 0.5, 0.005, None) is None


def test_orientation_counts_when_the_task_has_it() -> None:
    pos = np.full(T.shape, 1e-4)
    ori = np.where((T >= 1.0) & (T < 1.1), 0.2, 0.001)
    lt = lock_transient(T, pos, ori, [(1.0, 1.0)], 0.5, 0.005, 0.05)
    assert lt.peak_orientation == 0.2 and abs(lt.recovery_time - 0.1) < 1e-9
