"""Write a Rerun recording of a run and read it back.

Run: ``python examples/read_recording.py [OUT_DIR]``. The scalar series (``measures/min_r``,
``joints/q`` with a column per joint, ...) and the event log come back as numpy arrays and strings;
``rerun OUT_DIR/run.rrd`` shows the same recording in the viewer.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import ftcontrol
from ftcontrol.io import read_series, read_text_log
from ftcontrol.resources import shipped_scenario


def main(out: Path) -> None:
    scenario = ftcontrol.load_scenario(shipped_scenario("planar3r_line"))
    result = ftcontrol.run_scenario(scenario, out_dir=out, log=True)
    rrd = result.rrd_path
    t, min_r = read_series(rrd, "measures/min_r")
    print(f"{rrd}: min_r has {t.size} samples over {t[0]:.2f}..{t[-1]:.2f} s, "
          f"max {np.nanmax(min_r):.3f}")
    same = np.allclose(min_r, result.record.min_r[: result.record.size], equal_nan=True)
    print("same values as the run's trace:", bool(same))
    for line in read_text_log(rrd):
        print("event:", line)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ftcontrol-rrd-")))
