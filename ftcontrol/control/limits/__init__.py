"""Limits on the joint velocities, each returning its constraint rows (mink's manner):
:class:`JointBoxLimit` (position and speed limits as box bounds) and :class:`FloorLimit`
(mink's collision avoidance against a geom named ``floor``), :class:`ArtificialLimit`
(artificial joint ranges until the first failure). Any object with the
:class:`Limit` methods can be added to a controller."""

from ftcontrol.control.limits.artificial import ArtificialLimit
from ftcontrol.control.limits.base import Limit, LimitConstraint, WorkingJoints, combine_constraints
from ftcontrol.control.limits.floor import FLOOR_GEOM, FloorLimit, arm_geoms
from ftcontrol.control.limits.joint_box import JointBoxLimit

__all__ = ["ArtificialLimit", "FLOOR_GEOM", "FloorLimit", "JointBoxLimit", "Limit", "LimitConstraint", "WorkingJoints", "arm_geoms", "combine_constraints"]
