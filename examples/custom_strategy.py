"""Write a redundancy-resolution strategy and compare it with built-in ones.

Run: ``python examples/custom_strategy.py [OUT_DIR]``. The new strategy climbs the sum of
squares sum_i r_i^2 ... which is constant (n - m, the paper's eq. 6), so it behaves like
min-norm: a check that the comparison tells strategies apart. A strategy subclasses
:class:`ftcontrol.Strategy`, sets ``name``, returns QP terms from ``qp_terms`` and is added
to the registry with :func:`ftcontrol.register_strategy`.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import ftcontrol
from ftcontrol.control.strategies import StrategyContext, StrategyTerms, ascent_terms
from ftcontrol.experiments import compare_strategies
from ftcontrol.resources import shipped_scenario


@ftcontrol.register_strategy
class SumOfSquares(ftcontrol.Strategy):
    """Gradient ascent on sum_i r_i^2 (constant: n - m)."""

    name = "sum-of-squares"

    def qp_terms(self, ctx: StrategyContext) -> StrategyTerms:
        r = ctx.grad.measures.r
        g = 2.0 * r @ ctx.grad.dr  # d/dq sum r_i^2 = sum 2 r_i dr_i/dq
        return ascent_terms(ctx, g)


def main(out: Path) -> None:
    scenario = ftcontrol.load_scenario(shipped_scenario("planar3r_hold"))
    rows = compare_strategies(scenario, ["min-norm", "relative-maximin", "sum-of-squares"], out, log=False, show=False)
    for row in rows:
        print(f"{row['strategy']:>17}: final min r {row['final_min_r']:.3f}, "
              f"max error {row['pre_max_position_mm']:.3f} mm")
    by = {r["strategy"]: r for r in rows}
    print("sum-of-squares ends like min-norm:",
          bool(np.isclose(by["sum-of-squares"]["final_min_r"], by["min-norm"]["final_min_r"], atol=0.02)))
    print("plots:", ", ".join(p.name for p in sorted(out.glob("*.png"))))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ftcontrol-compare-")))
