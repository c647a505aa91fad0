"""Fault-tolerance measures of a raw Jacobian and of an MJCF arm.

Run: ``python examples/analyze_jacobian.py``. Prints the paper's eq. 25 example (every
single joint tolerant, r_i = 1/sqrt 2, yet the pairs {1,3} and {2,4} fatal) and the shipped
planar 3R arm on an optimal line t2 + t3 = pi (all r_i = 1/sqrt 3).
"""

from __future__ import annotations

import math

import numpy as np

import ftcontrol
from ftcontrol.core.measures import all_set_relative_manipulability
from ftcontrol.resources import shipped_model


def main() -> None:
    # eq. 25 of Roberts & Maciejewski (1996): a 2 x 4 Jacobian
    J = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]])
    ft = ftcontrol.fault_tolerance(J)
    print(f"w = {ft.w:.4f}, rank {ft.rank}, redundancy {ft.redundancy}")
    print("r_i =", np.round(ft.r, 4), "(1/sqrt 2 =", round(1 / math.sqrt(2), 4), ")")
    pairs = all_set_relative_manipulability(ft, 2)
    print("r_F of every pair:", {tuple(j + 1 for j in F): round(r, 4) for F, r in pairs.items()})
    worst = ftcontrol.worst_case_set(ft, 2)
    print(f"worst pair: joints {[j + 1 for j in worst.joints]}, r_F = {worst.r:.3g}")

    # an MJCF arm: the shipped planar 3R, x-y position task, on the optimal line t2 + t3 = pi
    kin = ftcontrol.ArmKinematics(ftcontrol.load_model(shipped_model("planar3r.xml")), "ee", "planar-xy")
    state = kin.evaluate(np.array([0.3, 1.2, math.pi - 1.2]), hessian=False)
    ft3 = ftcontrol.fault_tolerance(state.J)
    print(f"planar 3R: J is {state.J.shape[0]} x {state.J.shape[1]}, r_i = {np.round(ft3.r, 4)} "
          f"(1/sqrt 3 = {1 / math.sqrt(3):.4f})")


if __name__ == "__main__":
    main()
