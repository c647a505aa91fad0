"""The texts of a recording's ``events`` log: a failure, and its detection when delayed."""

from __future__ import annotations

import math

from ftcontrol.sim.trace import FailureEvent

__all__ = ["detection_text", "failure_text"]


def failure_text(ev: FailureEvent, r_txt: str) -> str:
    """The ``events`` entry at a failure: a locked joint's lock angle; a free joint's angle
    when its actuator was released (it swings from there until detection)."""
    if ev.mode == "free":
        return (f"joint {ev.joint} free-swinging at t={ev.time:.2f} s (actuator released, no torque), "
                f"failure angle {ev.failure_angle:.2f} rad, r={r_txt} before failure")
    return f"joint {ev.joint} {ev.mode} at t={ev.time:.2f} s, angle {ev.locked_angle:.2f} rad, r={r_txt} before failure"


def detection_text(ev: FailureEvent) -> str:
    """The ``events`` entry at a delayed detection; for a free joint, where its brake locked
    it and how far it swung from the failure angle (or that it stays passive)."""
    text = (f"controller detected the failure of joint {ev.joint} at t={ev.detected_time:.2f} s "
            f"(delay {ev.detected_time - ev.time:.3f} s)")
    if ev.mode != "free":
        return text
    if not math.isfinite(ev.locked_angle):
        return text + f"; no brake: the free joint stays passive (failed at {ev.failure_angle:.2f} rad)"
    return (text + f"; brake locked it at {ev.locked_angle:.2f} rad after a swing of "
            f"{ev.locked_angle - ev.failure_angle:+.3f} rad from the failure angle {ev.failure_angle:.2f} rad")
