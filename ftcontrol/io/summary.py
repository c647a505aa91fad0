"""Run summaries (``summary.json``) computed from a :class:`~ftcontrol.sim.trace.RunTrace`.

:func:`summarize` computes the values and returns them as the typed
:class:`~ftcontrol.io.summary_schema.Summary`, the one schema of ``summary.json`` (field
names, types, units, sign conventions and what ``null`` means: see that module, or
``docs/summary_format.md`` generated from it). ``Summary.dump()`` is the file's content.

No NaN or infinity is ever in a summary (``json.dumps(..., allow_nan=False)`` holds): a value
that cannot be computed is ``null``, with an entry in ``events`` saying why.

Pre-failure steps are those with ``t <`` the first failure's time; post-failure steps
those with ``t >=`` it (the transient before detection included).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ftcontrol.io.recovery import DEFAULT_RECOVERY_WINDOW, lock_transient, post_recovery_mask
from ftcontrol.io.summary_schema import SUMMARY_FORMAT, Summary
from ftcontrol.sim.trace import FailureEvent, RunTrace

__all__ = ["SUMMARY_FORMAT", "Summary", "csv_value", "null_nonfinite", "summarize", "tracking_stats"]


def _f(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def tracking_stats(pos_err: np.ndarray, ori_err: np.ndarray) -> dict[str, float | None]:
    """RMS and max of the position (m) and orientation (rad) errors; None where empty/NaN."""
    out: dict[str, float | None] = {"rms_position": None, "max_position": None, "rms_orientation": None, "max_orientation": None}
    if pos_err.size:
        out["rms_position"] = _f(float(np.sqrt(np.mean(pos_err**2))))
        out["max_position"] = _f(float(np.max(pos_err)))
    o = ori_err[np.isfinite(ori_err)] if ori_err.size else ori_err
    if o.size:
        out["rms_orientation"] = _f(float(np.sqrt(np.mean(o**2))))
        out["max_orientation"] = _f(float(np.max(o)))
    return out


def _task_completed(judge: dict[str, float | None], tolerance: float, orientation_tolerance: float | None) -> bool:
    """Max position error within ``tolerance`` and, when ``orientation_tolerance`` is given,
    max orientation error within it."""
    completed = judge["max_position"] is not None and judge["max_position"] <= tolerance
    if orientation_tolerance is not None and completed:
        mo = judge["max_orientation"]
        completed = mo is not None and mo <= orientation_tolerance
    return bool(completed)


def _locked_drift(rec: RunTrace) -> float:
    """Max ``|q_i - locked angle|`` over the failed joints, from each one's failure on (rad)."""
    k = rec.size
    t = rec.t[:k]
    d = 0.0
    for e in rec.failures:
        mask = t >= (e.detected_time if e.mode == "free" else e.time)  # a free joint is braked on detection
        if np.any(mask) and math.isfinite(e.locked_angle):
            d = max(d, float(np.max(np.abs(rec.q[:k][mask, e.index] - e.locked_angle))))
    return d


def _failure_entry(e: FailureEvent) -> dict[str, Any]:
    """One entry of ``failures``."""
    return {
        "joint": e.joint,
        "time": e.time,
        "detected_time": e.detected_time,
        "mode": e.mode,
        "failure_angle": _f(e.failure_angle),
        "locked_angle": _f(e.locked_angle),
        "guaranteed": e.guaranteed,
        "r_at_failure": _f(e.r_at_failure),
        "w_at_failure": _f(e.w_at_failure),
    }


def summarize(
    rec: RunTrace,
    *,
    scenario: str,
    strategy: str,
    seed: int,
    model: str,
    site: str,
    task: str,
    has_orientation: bool,
    scale: float,
    tolerance: float,
    orientation_tolerance: float,
    slack_solves: int,
    wall_time: float,
    complete: bool,
    status: str | None = None,
    recovery_window: float = DEFAULT_RECOVERY_WINDOW,
    start_measure: float | None = None,
    max_joint_speed: list[float] | None = None,
    warnings: Sequence[str] = (),
    events: Sequence[Mapping[str, Any]] = (),
    error: str | None = None,
) -> Summary:
    """The run's :class:`~ftcontrol.io.summary_schema.Summary` (``max_joint_speed``: rad/s
    per joint, measured in the physics by the simulation; ``warnings``: why the task was
    infeasible before any failure; ``events``: further events, e.g. a divergence, after the
    values found not computable here; ``error``: a failed run's exception, one line)."""
    out = _summary(rec, scenario=scenario, strategy=strategy, seed=seed, model=model, site=site, task=task,
                   has_orientation=has_orientation, scale=scale, tolerance=tolerance,
                   orientation_tolerance=orientation_tolerance, slack_solves=slack_solves, wall_time=wall_time,
                   complete=complete)
    rec_part = _recovery(rec, has_orientation=has_orientation, tolerance=tolerance,
                         orientation_tolerance=orientation_tolerance, window=recovery_window, complete=complete)
    out["tracking"]["post_recovery"] = rec_part.pop("post_recovery")
    out.update(rec_part)
    out["start_measure"] = start_measure
    out["max_joint_speed"] = None if max_joint_speed is None else [float(x) for x in max_joint_speed]
    out["status"] = status or ("complete" if complete else "interrupted")
    found: list[dict[str, Any]] = []
    out = null_nonfinite(out, found)
    if k := rec.size:
        for name, arr in (("final_min_r", rec.min_r), ("final_w", rec.w)):
            if out.get(name) is None and not math.isfinite(float(arr[k - 1])):
                found.append({"field": name, "reason": "not computable at the last step (NaN)"})
    out["events"] = found + [dict(e) for e in events]
    out["warnings"] = list(warnings)
    out["error"] = error
    return Summary.model_validate(out)


def _recovery(
    rec: RunTrace, *, has_orientation: bool, tolerance: float, orientation_tolerance: float, window: float, complete: bool
) -> dict[str, Any]:
    """``tracking.post_recovery``, ``lock_transient``, ``task_recovered`` and ``recovery_window``
    (see :mod:`ftcontrol.io.recovery`).

    ``task_recovered``: ``True`` when the task held over every post-failure step (completed:
    the post-recovery steps are a subset of them, so completion implies recovery, also when
    the recovery window covers the rest of the run, e.g. a lock at 3.1 s of a 3 s path with
    a 1 s window); otherwise ``None`` (not judged) when no step is left after the recovery
    windows, else the completion test on the post-recovery steps. ``False`` for a run that
    did not finish (``complete`` false), like ``task_completed``."""
    k = rec.size
    t, pos = rec.t[:k], rec.pos_err[:k]
    ori = rec.ori_err[:k] if has_orientation else np.full(k, np.nan)
    fails = [(float(e.time), float(e.detected_time)) for e in rec.failures]
    ori_tol = orientation_tolerance if has_orientation else None
    if not fails:
        return {"post_recovery": None, "lock_transient": None, "task_recovered": None, "recovery_window": window}
    mask = post_recovery_mask(t, fails, window)
    stats = tracking_stats(pos[mask], ori[mask])
    after = t >= min(f for f, _ in fails)
    recovered: bool | None
    if not complete:
        recovered = False
    elif _task_completed(tracking_stats(pos[after], ori[after]), tolerance, ori_tol):
        recovered = True  # held throughout: nothing to recover from, whatever is left after the window
    elif not mask.any():
        recovered = None  # lost inside a window that outlasts the run: not judged
    else:
        recovered = _task_completed(stats, tolerance, ori_tol)
    lt = lock_transient(t, pos, ori, fails, window, tolerance, ori_tol)
    return {
        "post_recovery": stats,
        "lock_transient": None if lt is None else lt._asdict(),
        "task_recovered": recovered,
        "recovery_window": window,
    }


def null_nonfinite(obj: Any, events: list[dict[str, Any]], path: str = "") -> Any:
    """``obj`` with every NaN / infinite float replaced by None, each one noted in ``events``."""
    if isinstance(obj, float) and not math.isfinite(obj):
        events.append({"field": path or "(value)", "reason": f"not computable ({obj!r})"})
        return None
    if isinstance(obj, dict):
        return {k: null_nonfinite(v, events, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [null_nonfinite(v, events, f"{path}[{i}]") for i, v in enumerate(obj)]
    return obj


def _summary(
    rec: RunTrace,
    *,
    scenario: str,
    strategy: str,
    seed: int,
    model: str,
    site: str,
    task: str,
    has_orientation: bool,
    scale: float,
    tolerance: float,
    orientation_tolerance: float,
    slack_solves: int,
    wall_time: float,
    complete: bool,
) -> dict[str, Any]:
    k = rec.size
    t = rec.t[:k]
    fails = rec.failures
    t_fail = fails[0].time if fails else math.inf
    pre = t < t_fail
    post = ~pre
    ori = rec.ori_err[:k] if has_orientation else np.full(k, np.nan)
    pre_stats = tracking_stats(rec.pos_err[:k][pre], ori[pre])
    post_stats: dict[str, float | None] = tracking_stats(rec.pos_err[:k][post], ori[post]) if fails else {
        "rms_position": None, "max_position": None, "rms_orientation": None, "max_orientation": None
    }
    judge = post_stats if fails else pre_stats
    completed = bool(_task_completed(judge, tolerance, orientation_tolerance if has_orientation else None) and complete)
    drift = _locked_drift(rec) if fails else None
    sim_time = float(t[-1] - t[0]) + (float(t[1] - t[0]) if k > 1 else 0.0) if k else 0.0
    minr_pre = rec.min_r[:k][pre]
    first = [e for e in fails if e.time == t_fail]  # joints failing at the first failure instant
    return {
        "format": SUMMARY_FORMAT,
        "scenario": scenario,
        "strategy": strategy,
        "seed": seed,
        "model": model,
        "site": site,
        "task": task,
        "joints": list(rec.joint_names),
        "scale": scale,
        "failures": [_failure_entry(e) for e in fails],
        "tracking": {"pre_failure": pre_stats, "post_failure": post_stats},
        "task_completed": completed,
        "tolerance": tolerance,
        "orientation_tolerance": orientation_tolerance,
        "min_r_pre_failure": _f(float(np.min(minr_pre))) if minr_pre.size else None,
        "min_r_at_failure": _f(float(minr_pre[-1])) if (fails and minr_pre.size) else None,
        "failed_joint_r_at_failure": _f(min(e.r_at_failure for e in first)) if fails else None,
        "failed_joint_w_at_failure": _f(min(e.w_at_failure for e in first)) if fails else None,
        "final_min_r": _f(float(rec.min_r[k - 1])) if k else None,
        "final_w": _f(float(rec.w[k - 1])) if k else None,
        "locked_drift_max": drift,
        "slack_solves": int(slack_solves),
        "joint_limit_steps": int(np.count_nonzero(rec.at_limit[:k])),
        "control_steps": int(k),
        "sim_time": sim_time,
        "wall_time": float(wall_time),
        "realtime_factor": float(sim_time / wall_time) if wall_time > 0 else None,
        "complete": bool(complete),
    }


def csv_value(v: Any) -> str:
    """One CSV cell: empty for None and non-finite floats, ``true``/``false`` for booleans,
    ``repr`` for floats (round-trips exactly)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)
