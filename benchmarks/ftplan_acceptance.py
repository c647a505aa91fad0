"""Issue 25's acceptance counts from one or more campaign ``results.csv`` files holding
min-norm, relative-maximin, relative-softmin and ft-plan rows on the same cells.

Cells are joined by (task variant, failed joints, failure time). Printed: the cells that all
three local strategies lose (``task_recovered`` false) and how many ft-plan recovers; the
cells they all recover and how many ft-plan loses.

    python benchmarks/ftplan_acceptance.py runs/findings/ftplan36/results.csv
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict

LOCAL = ("min-norm", "relative-maximin", "relative-softmin")


def main(paths: list[str]) -> None:
    by: dict[tuple[str, str, str], dict[str, str]] = defaultdict(dict)
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if row["failed_joints"]:
                    by[(row["task"], row["failed_joints"], row["failure_time"])][row["strategy"]] = row["task_recovered"]
    lost = [k for k, v in by.items() if all(v.get(s) == "false" for s in LOCAL)]
    kept = [k for k, v in by.items() if all(v.get(s) == "true" for s in LOCAL)]
    saved = [k for k in lost if by[k].get("ft-plan") == "true"]
    dropped = sorted(k for k in kept if by[k].get("ft-plan") == "false")
    print(f"failure cells {len(by)}; all three local strategies lose {len(lost)}, all three recover {len(kept)}")
    print(f"ft-plan recovers {len(saved)} of the {len(lost)} lost ({len(saved) / max(1, len(lost)):.0%}); "
          f"loses {len(dropped)} of the {len(kept)} recovered ({len(dropped) / max(1, len(kept)):.1%})")
    for k in dropped:
        print(f"  lost by ft-plan only: task {k[0]}, {k[1]} at {k[2]} s")
    counts = {s: sum(v.get(s) == "true" for v in by.values()) for s in (*LOCAL, "ft-plan")}
    print("recovered:", ", ".join(f"{s} {n}" for s, n in counts.items()))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit("usage: python benchmarks/ftplan_acceptance.py RESULTS.csv [...]")
    main(sys.argv[1:])
