"""How the post-failure tracking error depends on the locked joint's speed at the lock.

Run: ``PYTHONPATH=. python benchmarks/lock_transient.py``.

For the planar 3R campaign scenario (``scenarios/campaign_planar3r.toml``), every joint and
four failure times, under min-norm and relative-maximin: the commanded speed of the failed
joint in the last control step before its brake engages, the post-failure maximum
position error, and their correlation. Prints one line per strategy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ftcontrol.experiments.runner import run_scenario
from ftcontrol.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """Command-line entry point."""
    sc0 = load_scenario(ROOT / "scenarios" / "campaign_planar3r.toml")
    for strategy in ("min-norm", "relative-maximin"):
        rows = []
        for i, joint in enumerate(("j1", "j2", "j3")):
            for t in (0.375, 1.125, 1.875, 2.625):
                sc = sc0.with_overrides(failures=[{"joint": joint, "time": t, "mode": "locked", "detection_delay": 0.0}])
                res = run_scenario(sc, strategy=strategy)
                rec = res.record
                k = int(np.searchsorted(rec.t, t)) - 1
                rows.append((abs(rec.qdot_cmd[k, i]), res.summary["tracking"]["post_failure"]["max_position"] * 1e3))
        v = np.asarray(rows)
        print(
            f"{strategy:17s} median |qdot| of the failed joint at the lock {np.median(v[:, 0]):.3f} rad/s, "
            f"median post-failure max error {np.median(v[:, 1]):.2f} mm, correlation {np.corrcoef(v[:, 0], v[:, 1])[0, 1]:.2f}"
        )


if __name__ == "__main__":
    main()
