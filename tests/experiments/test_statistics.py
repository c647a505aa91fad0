"""Campaign statistics against independent truth: the Wilson interval's defining score
equation (solved by bisection), scipy's exact binomial test, and counting."""

from __future__ import annotations

import math

import pytest
from scipy.stats import binomtest

from ftcontrol.experiments.campaign.statistics import Z95, completion_curve, mcnemar_exact_p, wilson_interval


def _score_root(k: int, n: int, lo: float, hi: float) -> float:
    """The p in (lo, hi) where |k/n - p| = z sqrt(p (1-p)/n) (bisection)."""
    f = lambda p: abs(k / n - p) - Z95 * math.sqrt(p * (1 - p) / n)  # noqa: E731
    a, b = lo, hi
    for _ in range(200):
        m = (a + b) / 2
        if (f(a) > 0) == (f(m) > 0):
            a = m
        else:
            b = m
    return (a + b) / 2


@pytest.mark.parametrize(("k", "n"), [(1, 10), (7, 10), (81, 263), (50, 100), (999, 1000), (3, 28)])
def test_wilson_endpoints_solve_the_score_equation(k: int, n: int) -> None:
    lo, hi = wilson_interval(k, n)
    p = k / n
    assert 0 <= lo < p < hi <= 1
    assert lo == pytest.approx(_score_root(k, n, 1e-15, p), abs=1e-9)
    assert hi == pytest.approx(_score_root(k, n, p, 1 - 1e-15), abs=1e-9)


def test_wilson_at_the_edges() -> None:
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and 0 < hi < 0.2
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and 0.8 < lo < 1
    with pytest.raises(ValueError):
        wilson_interval(3, 0)


@pytest.mark.parametrize(("a", "b"), [(0, 5), (3, 7), (10, 10), (1, 12), (25, 40), (0, 1)])
def test_mcnemar_matches_the_exact_binomial_test(a: int, b: int) -> None:
    assert mcnemar_exact_p(a, b) == pytest.approx(binomtest(a, a + b, 0.5).pvalue, rel=1e-12)
    assert mcnemar_exact_p(a, b) == mcnemar_exact_p(b, a)


def test_no_discordant_cell_is_never_significant() -> None:
    assert mcnemar_exact_p(0, 0) == 1.0


def test_completion_curve_counts() -> None:
    errs = [0.001, 0.004, None, 0.02, float("nan"), 0.0005]
    curve = completion_curve(errs, [0.0005, 0.002, 0.005, 0.05])
    assert curve == [1 / 6, 2 / 6, 3 / 6, 4 / 6]


def test_holm_adjustment_by_hand() -> None:
    from ftcontrol.experiments.campaign.evaluation import holm_adjusted

    # sorted p: 0.01 (x3), 0.02 (x2) -> 0.04, 0.03 (x1) -> 0.04 (monotone), unsorted input order kept
    assert holm_adjusted([0.03, 0.01, 0.02]) == pytest.approx([0.04, 0.03, 0.04])
    assert holm_adjusted([0.5, 0.9]) == [1.0, 1.0] and holm_adjusted([]) == []
