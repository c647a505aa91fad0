"""Timing of the fault-tolerance pipeline on a 7-DOF KUKA iiwa 14 with a pose task.

Run: ``PYTHONPATH=. python benchmarks/bench_measures.py [--repeat R] [--number N]``.

Times (median over ``repeat`` runs of ``number`` calls each, microseconds per call):
the spatial Jacobian (``ArmKinematics.spatial_jacobian``, i.e. ``mj_jacSite``), the analytic
task Hessian (``task_hessian``), ``fault_tolerance``, ``fault_tolerance_gradient``, the
total of one analytic update (``set_q`` + Jacobian + Hessian + gradient), and for
comparison the central finite-difference Hessian (``hessian_fd``, 2n Jacobian
evaluations) and the total with it. Uses ``models/kuka_iiwa14.xml`` (site ``ee``) when
present, else the MuJoCo Menagerie ``kuka_iiwa_14/scene.xml`` (site ``attachment_site``).
"""

from __future__ import annotations

import argparse
import statistics
import timeit
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from ftcontrol.core.gradients import fault_tolerance_gradient
from ftcontrol.core.kinematics import ArmKinematics, load_model
from ftcontrol.core.measures import fault_tolerance

ROOT = Path(__file__).resolve().parents[1]
PROJECT_IIWA = ROOT / "models" / "kuka_iiwa14.xml"
MENAGERIE_IIWA = ROOT.parent / "shared" / "menagerie" / "kuka_iiwa_14" / "scene.xml"


def median_us(fn: Callable[[], object], repeat: int, number: int) -> float:
    """Median over ``repeat`` runs of the time per call (microseconds)."""
    fn()  # warm up
    runs = timeit.repeat(fn, repeat=repeat, number=number)
    return statistics.median(runs) / number * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=2000)
    args = ap.parse_args()

    if PROJECT_IIWA.is_file():
        path, site = PROJECT_IIWA, "ee"
    elif MENAGERIE_IIWA.is_file():
        path, site = MENAGERIE_IIWA, "attachment_site"
    else:
        raise SystemExit("no iiwa model found")
    model = load_model(path)
    arm = ArmKinematics(model, site, "pose")
    data = mujoco.MjData(model)
    q = np.array([0.3, 0.6, -0.4, -1.2, 0.5, 0.8, -0.2])
    arm.set_q(data, q)
    J6 = arm.spatial_jacobian(data).copy()
    J = arm.jacobian(data).copy()
    H = arm.task_hessian(J6)
    R, N = args.repeat, args.number
    rows_idx = np.asarray(arm.task.rows)
    row_scale = np.where(rows_idx < 3, 1.0 / arm.scale, 1.0)[:, None]

    def total_analytic() -> object:
        arm.set_q(data, q)
        j6 = arm.spatial_jacobian(data)
        jj = j6[rows_idx] * row_scale
        return fault_tolerance_gradient(jj, arm.task_hessian(j6))

    def total_fd() -> object:
        st = arm.evaluate(q, hessian=True, method="fd")
        return fault_tolerance_gradient(st.J, st.H)

    table = [
        ("set_q (mj_kinematics + mj_comPos)", median_us(lambda: arm.set_q(data, q), R, N)),
        ("spatial_jacobian (mj_jacSite)", median_us(lambda: arm.spatial_jacobian(data), R, N)),
        ("task_hessian (analytic)", median_us(lambda: arm.task_hessian(J6), R, N)),
        ("fault_tolerance", median_us(lambda: fault_tolerance(J), R, N)),
        ("fault_tolerance_gradient", median_us(lambda: fault_tolerance_gradient(J, H), R, N)),
        ("total, analytic Hessian", median_us(total_analytic, R, N)),
        ("evaluate(q) analytic + gradient", median_us(lambda: fault_tolerance_gradient(*arm.evaluate(q)), R, N)),
        ("hessian_fd (2n Jacobians)", median_us(lambda: arm.hessian_fd(q), R, max(N // 10, 1))),
        ("total, finite-difference Hessian", median_us(total_fd, R, max(N // 10, 1))),
    ]
    err = float(np.abs(arm.task_hessian(J6) - arm.hessian_fd(q)).max())
    print(f"model: {path} (site {site!r}), task pose, n = {arm.n}, m = {arm.m}")
    print(f"median of {R} repeats; max |H_analytic - H_fd| = {err:.2e}")
    width = max(len(name) for name, _ in table)
    print(f"{'step':<{width}}  {'us/call':>9}")
    print(f"{'-' * width}  {'-' * 9}")
    for name, us in table:
        print(f"{name:<{width}}  {us:9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
