"""Build a MuJoCo (MJCF) serial arm from a Denavit-Hartenberg table.

This module gathers the public names of :mod:`ftcontrol.io.dh_table` (reading and
validating tables, forward kinematics) and :mod:`ftcontrol.io.dh_mjcf` (the MJCF writer).

Two conventions are supported (units: metres and radians; revolute joints only):

* **standard** (distal) DH: the transform from frame ``i-1`` to frame ``i`` is
  ``T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``;
* **modified** (proximal, Craig) DH: ``T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i)``,
  where row ``i`` of the table stores ``a_{i-1}`` and ``alpha_{i-1}``, i.e. each row's
  ``a`` and ``alpha`` apply *before* its joint.

``theta`` is the joint offset: at ``q = 0`` the arm is in the configuration the table
describes. In the generated MJCF every hinge rotates about its body's local ``z`` axis;
the offset ``theta`` is folded into the body orientation (``quat``), so MuJoCo's joint
angle equals ``q`` exactly.

The end-effector site ``ee`` is at the origin of the last frame: for standard DH after
the last row's full transform, for modified DH after the last row's ``Rz Tz`` (a tool or
flange offset beyond that would need a further, fixed, row, which these tables cannot
express).

Accuracy: the generated model reproduces the DH chain to rounding error, except that
MuJoCo's compiler treats a body or site offset smaller than about 1e-6 (metres, or the
equivalent rotation) as no offset at all; entries that small give errors below ~1e-6 m.
Link offsets shorter than 1e-6 m get no capsule.

Example table (CSV, header required, any column order, extra columns ignored, blank
lines and ``#`` comments ignored)::

    # KUKA LBR iiwa 14, standard DH
    a,d,alpha,theta
    0,0.36,-1.5707963267948966,0
    ...
"""

from __future__ import annotations

from ftcontrol.io.dh_mjcf import DEFAULT_VELOCITY_LIMIT, dh_to_mjcf, write_dh_model
from ftcontrol.io.dh_table import REQUIRED_COLUMNS, DHRow, DHTable, dh_forward, dh_transform, read_dh_table

__all__ = [
    "DEFAULT_VELOCITY_LIMIT",
    "REQUIRED_COLUMNS",
    "DHRow",
    "DHTable",
    "read_dh_table",
    "dh_transform",
    "dh_forward",
    "dh_to_mjcf",
    "write_dh_model",
]
