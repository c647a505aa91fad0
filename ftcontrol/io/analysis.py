"""What ``ftcontrol analyze`` computes and prints, and the run summary printed by ``run``.

* :func:`declared_task`: the task a model declares for itself, an MJCF custom text
  ``<custom><text name="ftcontrol_task" data="planar-xy"/></custom>`` (the shipped planar
  arms declare ``planar-xy``); ``analyze`` uses it when ``--task`` is not given.
* :func:`analyze_report`: the ``analyze --json`` object of a Jacobian.
* :func:`print_analysis`: the same, for reading: values rounded (below 1e-12: ``0``), a
  warning at a singular configuration, an explanation when every K-set is zero.
* :func:`print_summary`: the short summary of one run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ftcontrol.errors import InputError
from ftcontrol.io.console import Column, console, fmt_number, print_table
from ftcontrol.io.summary import null_nonfinite

__all__ = ["TASK_TEXT", "analyze_report", "declared_task", "print_analysis", "print_summary", "slide_note"]

TASK_TEXT = "ftcontrol_task"
"""Name of the MJCF custom text holding a model's natural task."""

MAX_SETS_PRINTED = 12
"""K-sets listed in the printed table (worst first); ``--json`` lists all."""

MAX_FAILURE_SETS = 50_000
"""Most K-joint failure sets ``C(n, K)`` that :func:`analyze_report` enumerates (each costs an
SVD: 50 000 sets of a 40 x 60 Jacobian take about 5 s here)."""


def declared_task(model: Any) -> str | None:
    """The task declared by a MuJoCo model's custom text :data:`TASK_TEXT`, or ``None``."""
    import mujoco

    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, TASK_TEXT)
    if tid < 0:
        return None
    adr, size = int(model.text_adr[tid]), int(model.text_size[tid])
    raw = bytes(model.text_data[adr: adr + size]).split(b"\0", 1)[0]
    return raw.decode().strip() or None


def slide_note(kin: Any) -> dict[str, Any]:
    """``{"slide_joints": [...]}`` for an arm with slide (prismatic) joints, else ``{}``: their
    ``r_i`` compare ``L`` metres of travel with a hinge's radian
    (:mod:`ftcontrol.core.kinematics`, the scaling rule)."""
    slides = [nm for nm, hinge in zip(kin.joint_names, kin.is_hinge) if not hinge]
    return {"slide_joints": slides} if slides else {}


def analyze_report(
    J: np.ndarray, joint_names: Sequence[str], *, failures: int = 1, scale: float | None = None, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The ``ftcontrol analyze --json`` object for Jacobian ``J`` (its keys: ``docs/cli.md``, "ftcontrol analyze").

    Full-precision values; ``singular`` is true when the rank is below the task dimension
    ``m`` (the measures are then the constrained ones of the paper's Section V). A value
    that cannot be represented (an overflow to infinity, a NaN) is ``None``, with an entry
    ``{"field", "reason"}`` in ``events`` (strict JSON).

    Raises:
        InputError: ``failures`` outside ``1..n``, or more than :data:`MAX_FAILURE_SETS` sets.
    """
    from ftcontrol.core.measures import all_set_relative_manipulability, fault_tolerance, intolerant_joints, worst_case_set

    m, n = J.shape
    if failures < 1 or failures > n:
        raise InputError(f"must be in 1..{n}, got {failures}", field="--failures")
    if math.comb(n, failures) > MAX_FAILURE_SETS:
        raise InputError(f"{n} joints have C({n}, {failures}) = {math.comb(n, failures):.3g} failure sets of "
                         f"{failures}, more than the {MAX_FAILURE_SETS} enumerated; use a smaller K", field="--failures")
    ft = fault_tolerance(J)
    rep: dict[str, Any] = {
        "m": m,
        "n": n,
        "joints": list(joint_names),
        "w": ft.w,
        "r": ft.r.tolist(),
        "w_reduced": ft.w_reduced.tolist(),
        "min_r": ft.min_r,
        "min_w_reduced": ft.min_w_reduced,
        "singular_values": ft.singular_values.tolist(),
        "rank": ft.rank,
        "redundancy": ft.redundancy,
        "singular": ft.rank < m,
        "intolerant": [joint_names[i] for i in intolerant_joints(ft.r)],
        "scale": scale,
    }
    if extra:
        rep.update(extra)
    if failures >= 2:
        sets = all_set_relative_manipulability(ft, failures)
        rep["sets"] = [{"joints": [joint_names[i] for i in F], "r": r, "w": r * ft.w} for F, r in sets.items()]
        ws = worst_case_set(ft, failures)
        rep["worst_set"] = {"joints": [joint_names[i] for i in ws.joints], "r": ws.r, "w": ws.w}
    events: list[dict[str, str]] = []
    rep = null_nonfinite(rep, events)
    rep["events"] = events
    return rep


def _f6(x: Any) -> str:
    return fmt_number(x, 4)


def _print_sets(con: Any, rep: dict[str, Any]) -> None:
    """The K-set table (worst first), or one line when K exceeds the redundancy."""
    k = len(rep["sets"][0]["joints"])
    ws = rep["worst_set"]
    if k > rep["redundancy"]:
        con.print(f"{k}-joint failures: every one of the {len(rep['sets'])} sets has r_F = 0, because {k} failures exceed "
                  f"the degree of redundancy n - rank = {rep['redundancy']}: no {k} locked joints leave a full-rank Jacobian "
                  "(Theorem 3: r_F = 0 for |F| > n - m).")
        return
    sets = sorted(rep["sets"], key=lambda s: (s["r"] is None, s["r"] or 0.0))  # a None (not computable) last
    rows = [{"joints": ",".join(s["joints"]), "r": s["r"], "w": s["w"]} for s in sets[:MAX_SETS_PRINTED]]
    cols = (Column("joints", "joints", key_column=True, fmt=str), Column("r", "r_F", "relative manipulability with F locked", _f6),
            Column("w", "w_F", "reduced manipulability r_F w", _f6))
    more = len(sets) - len(rows)
    print_table(f"{k}-joint failure sets F, worst first", cols, rows, con=con,
                note=f"... {more} more sets (--json lists all)" if more > 0 else "")
    con.print(f"worst set: {','.join(ws['joints'])}  r_F = {_f6(ws['r'])}")


def print_analysis(rep: dict[str, Any], *, task_hint: str = "") -> None:
    """Print an :func:`analyze_report` for reading (``task_hint``: a line printed first)."""
    con = console()
    if task_hint:
        con.print(f"[yellow]note:[/yellow] {task_hint}")
    head = f"m = {rep['m']} task rows, n = {rep['n']} joints, rank {rep['rank']}, redundancy {rep['redundancy']}"
    if rep.get("scale") is not None:
        head += f", linear rows scaled by 1/L, L = {rep['scale']:.4g} m"
    con.print(head)
    if "task" in rep:
        con.print(f"model {rep.get('model')}, site {rep.get('site')}, task {rep['task']}")
    if "site_position" in rep:
        x, y, z = rep["site_position"]
        con.print(f"site {rep.get('site')} at ({x:.4f}, {y:.4f}, {z:.4f}) m (world frame) in this configuration")
    if rep.get("slide_joints"):
        con.print(f"[yellow]note:[/yellow] slide joints {', '.join(rep['slide_joints'])}: their r_i count L = "
                  f"{rep['scale']:.4g} m of travel as one radian of a hinge (--scale sets L)")
    if rep.get("singular"):
        con.print(f"[yellow]warning:[/yellow] singular configuration (rank {rep['rank']} < {rep['m']} task rows): w, w_i and "
                  f"r_i below are the constrained measures (paper Sec. V: products of the {rep['rank']} nonzero singular "
                  "values, r_i = w_i / w over the remaining null space).")
    con.print(f"w = {_f6(rep['w'])}   min r_i = {_f6(rep['min_r'])}   min w_i = {_f6(rep['min_w_reduced'])}")
    rows = [{"joint": j, "r": r, "w": w, "note": "[red]intolerant[/red]" if j in rep["intolerant"] else ""}
            for j, r, w in zip(rep["joints"], rep["r"], rep["w_reduced"])]
    cols = (Column("joint", "joint", key_column=True, fmt=str), Column("r", "r_i", "relative manipulability, joint i locked", _f6),
            Column("w", "w_i", "reduced manipulability r_i w", _f6), Column("note", "", fmt=str))
    print_table("single failures (joint i locked)", cols, rows, con=con)
    con.print("intolerant joints (r_i = 0: locking it leaves the arm singular): " + (", ".join(rep["intolerant"]) or "none"))
    if "sets" in rep:
        _print_sets(con, rep)


def _mm(x: Any) -> str:
    return "-" if x is None else fmt_number(float(x) * 1e3) + " mm"


def _mrad(x: Any) -> str:
    return "-" if x is None else fmt_number(float(x) * 1e3) + " mrad"


def _tracking(label: str, st: dict[str, Any]) -> str:
    return (f"  tracking {label}: rms {_mm(st['rms_position'])}, max {_mm(st['max_position'])}"
            + (f", orientation max {_mrad(st['max_orientation'])}" if st.get("max_orientation") is not None else ""))


def _recovered(s: dict[str, Any]) -> str:
    """``task_recovered`` in words, with the recovery window it is judged after."""
    rec, window = s.get("task_recovered"), s.get("recovery_window")
    after = f" ({window:g} s after detection)" if window is not None else ""
    if rec is None:
        return f"not judged (the run ended inside the recovery window{after})"
    return fmt_number(rec) + after


def print_summary(s: dict[str, Any]) -> None:
    """Short human-readable summary of one run (a run summary, ``ftcontrol.io.summary``)."""
    con = console()
    pre, post = s["tracking"]["pre_failure"], s["tracking"]["post_failure"]
    con.print(f"[bold]{s['scenario']}[/bold]  strategy [cyan]{s['strategy']}[/cyan]  ({s['task']} task, {len(s['joints'])} joints)")
    for w in s.get("warnings", []):
        con.print(f"  [yellow]warning:[/yellow] {w}")
    for f in s["failures"]:
        held = ("never braked (swung freely to the end)" if f["locked_angle"] is None
                else f"at {f['locked_angle']:.4f} rad")
        con.print(
            f"  failure: {f['joint']} {'locked' if f.get('mode', 'locked') == 'locked' else 'failed free'} at t = "
            f"{f['time']:.3f} s (detected {f['detected_time']:.3f} s) {held}; r = {fmt_number(f['r_at_failure'])}, "
            f"w_i = {fmt_number(f['w_at_failure'], 4)}"
        )
    if s["failures"]:
        con.print(_tracking("pre-failure", pre))
        con.print(_tracking("post-failure", post))
        r_line = f"min r pre-failure {fmt_number(s['min_r_pre_failure'])}" + (
            f", at failure {fmt_number(s['min_r_at_failure'])}" if s.get("min_r_at_failure") is not None else "")
    else:
        con.print(_tracking("(no failure)", pre))
        r_line = f"min r over the run {fmt_number(s['min_r_pre_failure'])}"
    con.print(f"  task completed: {fmt_number(s['task_completed'])} (tolerance {s['tolerance'] * 1e3:.1f} mm)"
              + (f"; task recovered: {_recovered(s)}" if s["failures"] else ""))
    con.print(f"  {r_line}; final min r {fmt_number(s['final_min_r'])}, final w {fmt_number(s['final_w'], 4)}")
    rt = s.get("realtime_factor")
    con.print(f"  slack solves {s['slack_solves']}, steps at a joint limit {s['joint_limit_steps']}, "
              f"locked drift {_mrad(s['locked_drift_max'])}")
    con.print(f"  {s['sim_time']:.2f} s simulated in {s['wall_time']:.2f} s"
              + (f" ({fmt_number(rt, 2)}x real time)" if rt is not None else ""))
