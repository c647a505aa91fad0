"""ftcontrol: fault-tolerant redundancy resolution for kinematically redundant arms.

The local fault-tolerance measures of Roberts and Maciejewski (IEEE T-RA 12(4), 1996),
their analytic gradients, a QP resolved-rate controller that climbs them, MuJoCo
simulation with scripted locked-joint failures, and Rerun logging.
"""

from __future__ import annotations

__version__ = "0.1.0"
