"""Statistics a reviewer accepts for campaign results: the Wilson score interval of a
completion rate, the exact McNemar test of two strategies paired on the same cells, and the
completion rate as a function of the tolerance.

* Wilson (1927): the 95 % interval of a proportion ``p = k/n`` is the set of ``p`` whose score
  test does not reject, ``|k/n - p| <= z sqrt(p (1 - p) / n)``, i.e.

      (k/n + z^2/(2n) +- z sqrt(k/n (1 - k/n)/n + z^2/(4n^2))) / (1 + z^2/n),  z = 1.95996...

  It stays inside [0, 1] and is sensible for k = 0 or k = n (unlike the normal interval).
* McNemar, exact: of the cells where exactly one of strategies A and B completes (``a_only``,
  ``b_only``), under the null hypothesis either is equally likely, so ``a_only ~ Bin(a_only +
  b_only, 1/2)``; the two-sided p-value is ``min(1, 2 P(X <= min(a_only, b_only)))``. With no
  discordant cell p = 1: no difference is ever called significant on zero variance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_TOLERANCES", "Z95", "completion_curve", "mcnemar_exact_p", "wilson_interval"]

Z95 = 1.959963984540054
"""The 97.5 % quantile of the standard normal distribution."""

DEFAULT_TOLERANCES: tuple[float, ...] = tuple(float(x) for x in np.round(np.geomspace(0.0005, 0.05, 21), 7))
"""Position tolerances (m) of the tolerance curve: 0.5 mm to 50 mm, geometric steps."""


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of the proportion ``k/n`` (module docstring).

    Raises:
        ValueError: ``n < 1`` or ``k`` outside ``[0, n]``.
    """
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact_p(a_only: int, b_only: int) -> float:
    """Two-sided exact McNemar p-value from the discordant counts (module docstring)."""
    if a_only < 0 or b_only < 0:
        raise ValueError(f"counts must be >= 0, got {a_only}, {b_only}")
    n = a_only + b_only
    if n == 0:
        return 1.0
    k = min(a_only, b_only)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def completion_curve(max_errors: Sequence[float | None], tolerances: Sequence[float] = DEFAULT_TOLERANCES) -> list[float]:
    """For each tolerance ``tol`` (m), the fraction of cells whose error figure (e.g. the
    post-recovery maximum position error, m) is ``<= tol``; a missing figure (None or NaN)
    counts as not completed."""
    e = np.asarray([np.inf if v is None or not math.isfinite(v) else v for v in max_errors], dtype=np.float64)
    if e.size == 0:
        return [math.nan for _ in tolerances]
    tol: NDArray[np.float64] = np.asarray(tolerances, dtype=np.float64)
    return [float(x) for x in (e[None, :] <= tol[:, None]).mean(axis=1)]
