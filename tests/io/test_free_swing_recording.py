"""The Rerun recording of a free-swinging failure shows the swing: the recorded angle of the
free joint moves from its failure angle to its lock angle between failure and detection, and
the event texts say free and give both angles."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from conftest import SCENARIOS

from ftcontrol.experiments.runner import run_scenario
from ftcontrol.io.rerun_read import read_series, read_text_log_entries
from ftcontrol.sim.scenario import load_scenario


def test_free_failure_recording_shows_the_swing_and_both_angles(tmp_path: Path) -> None:
    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml")
    sc = sc.with_overrides(path={**sc.path.model_dump(exclude_none=True), "duration": 1.0, "settle": 0.2},
                           failures=[{"joint": "j2", "time": 0.3, "mode": "free", "detection_delay": 0.2}])
    res = run_scenario(sc, strategy="min-norm", out_dir=tmp_path / "run", log=True)
    f = res.summary["failures"][0]
    assert f["mode"] == "free" and abs(f["locked_angle"] - f["failure_angle"]) > 0.01  # it swung
    rrd = tmp_path / "run" / "run.rrd"
    t, q = read_series(rrd, "joints/q", "j2")
    before = q[np.argmin(np.abs(t - f["time"]))]
    after = q[np.argmin(np.abs(t - (f["detected_time"] + 0.05)))]
    assert abs(before - f["failure_angle"]) < 5e-3 and abs(after - f["locked_angle"]) < 5e-3
    texts = [e.text for e in read_text_log_entries(rrd)]
    fail = [x for x in texts if x.startswith("joint j2 free-swinging at t=0.30 s")]
    assert len(fail) == 1 and f"failure angle {f['failure_angle']:.2f} rad" in fail[0]
    det = [x for x in texts if x.startswith("controller detected the failure of joint j2")]
    assert len(det) == 1 and f"brake locked it at {f['locked_angle']:.2f} rad" in det[0]
    assert f"{f['locked_angle'] - f['failure_angle']:+.3f} rad" in det[0] and math.isfinite(f["locked_angle"])
