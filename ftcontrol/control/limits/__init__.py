"""Limits on the joint velocities, each returning its constraint rows (mink's manner):
:class:`JointBoxLimit` (position and speed limits as box bounds), :class:`RangeLimit` and
:class:`JointVelocityLimit` (tighter boxes, slower joints), :class:`ArtificialLimit`
(artificial joint ranges until the first failure) and :class:`FloorLimit` (mink's collision
avoidance against a geom named ``floor``) and :class:`ObstacleLimit` (a velocity damper
against a scenario's ``[[obstacles]]``). Any object with the :class:`Limit` methods can be
given to a controller; the registry (:func:`register_limit`, :func:`make_limit`) builds them
from declarations such as a scenario's ``[[limits]]`` tables."""

from ftcontrol.control.limits.artificial import ArtificialLimit
from ftcontrol.control.limits.base import (
    BoxBounds,
    BoxLimit,
    Limit,
    LimitConstraint,
    WorkingJoints,
    box_constraint,
    combine_constraints,
)
from ftcontrol.control.limits.floor import FLOOR_GEOM, FloorLimit, arm_geoms
from ftcontrol.control.limits.obstacles import ObstacleLimit
from ftcontrol.control.limits.joint_box import UNLIMITED, JointBoxLimit, JointVelocityLimit, RangeLimit
from ftcontrol.control.limits.registry import LIMITS, LimitContext, LimitFactory, limit_names, make_limit, make_limits, register_limit

__all__ = [
    "FLOOR_GEOM",
    "LIMITS",
    "UNLIMITED",
    "ArtificialLimit",
    "BoxBounds",
    "BoxLimit",
    "FloorLimit",
    "JointBoxLimit",
    "JointVelocityLimit",
    "Limit",
    "LimitConstraint",
    "LimitContext",
    "LimitFactory",
    "ObstacleLimit",
    "RangeLimit",
    "WorkingJoints",
    "arm_geoms",
    "box_constraint",
    "combine_constraints",
    "limit_names",
    "make_limit",
    "make_limits",
    "register_limit",
]
