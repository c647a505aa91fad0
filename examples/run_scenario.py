"""Run a shipped scenario from Python and read its summary.

Run: ``python examples/run_scenario.py [OUT_DIR]`` (default: a temporary folder). The
planar 3R holds a point while the controller raises min_i r_i; the summary (the same as
``summary.json``) is a plain dict.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import ftcontrol
from ftcontrol.resources import shipped_scenario


def main(out: Path) -> None:
    scenario = ftcontrol.load_scenario(shipped_scenario("planar3r_hold"))
    result = ftcontrol.run_scenario(scenario, strategy="relative-maximin", out_dir=out, log=False)
    s = result.summary
    print(f"{s['scenario']}: strategy {s['strategy']}, task completed: {s['task_completed']}")
    print(f"max position error {s['tracking']['pre_failure']['max_position'] * 1e3:.3f} mm, "
          f"min r {s['min_r_pre_failure']:.3f} -> final min r {s['final_min_r']:.3f}")
    on_disk = json.loads((out / "summary.json").read_text())
    print(f"summary.json has {len(on_disk)} keys, e.g. {sorted(on_disk)[:5]}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ftcontrol-run-")))
