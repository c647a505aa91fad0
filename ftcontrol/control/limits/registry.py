"""The limit registry: the one place that knows every limit type's name and how to build it
from a declaration (a scenario's ``[[limits]]`` table, or a mapping given to
:func:`~ftcontrol.experiments.run_scenario`'s ``limits``).

A declaration is a mapping with ``type`` (a registered name) and that type's keys::

    [[limits]]
    type = "joint-velocity"     # |qdot_i| <= max on the joints named (default: all)
    joints = ["j2", "j4"]
    max = 0.05                  # rad/s

    [[limits]]
    type = "joint-box"          # tighter ranges (rad) and/or speeds on some joints, for good
    joints = ["j2"]
    lower = [-1.0]
    upper = [1.0]
    # max = 0.5                 # rad/s (default: the arm's speed limits)

    [[limits]]
    type = "artificial"         # the same keys, switched off at the first failure

    [[limits]]
    type = "floor"              # keep the arm's geoms margin metres above a geom named floor
    margin = 0.02

    [[limits]]
    type = "obstacles"          # keep the arm margin metres from the [[obstacles]] (velocity damper;
    margin = 0.02               # added with these defaults to every scenario with obstacles)
    influence = 0.1             # m beyond the margin where the rows start
    approach_speed = 0.5        # m/s allowed at the influence distance

A user limit joins with :func:`register_limit` (a factory of the declaration's keys and a
:class:`LimitContext`) and is then declarable by its name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.limits.base import Limit
from ftcontrol.control.limits.floor import FloorLimit
from ftcontrol.control.limits.joint_box import JointVelocityLimit, RangeLimit
from ftcontrol.control.limits.obstacles import DEFAULT_APPROACH_SPEED, DEFAULT_INFLUENCE, DEFAULT_MARGIN, ObstacleLimit
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import InputError

__all__ = ["LIMITS", "LimitContext", "LimitFactory", "limit_names", "make_limit", "make_limits", "register_limit"]


@dataclass(frozen=True)
class LimitContext:
    """What a limit factory may use.

    Attributes:
        kinematics: the arm.
        velocity_limits: ``(n,)`` the arm's speed limits (rad/s).
        limit_gain: the controller's position-limit gain in (0, 1].
        certified_ranges: a function returning the ``(n, 2)`` certified artificial joint ranges
            of the run (:mod:`ftcontrol.sim.ft_limits`), computed when first called; None when the
            caller cannot certify (outside a simulation).
    """

    kinematics: ArmKinematics
    velocity_limits: NDArray[np.float64]
    limit_gain: float = 0.5
    certified_ranges: Callable[[], NDArray[np.float64]] | None = None


LimitFactory = Callable[[Mapping[str, Any], LimitContext], Limit]
"""``factory(keys, context)``: a limit from a declaration's keys (``type`` removed). Raise
:class:`~ftcontrol.errors.InputError` with ``field`` set to the key at fault."""

_REGISTRY: dict[str, LimitFactory] = {}


def register_limit(name: str, factory: LimitFactory) -> LimitFactory:
    """Make ``factory`` the builder of limit type ``name`` (replacing an earlier one)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a limit type needs a non-empty name, got {name!r}")
    if not callable(factory):
        raise TypeError(f"register_limit needs a callable factory, got {factory!r}")
    _REGISTRY[name] = factory
    return factory


def limit_names() -> tuple[str, ...]:
    """Every registered limit type, shipped ones first."""
    return tuple(_REGISTRY)


def _keys(keys: Mapping[str, Any], allowed: set[str], kind: str) -> None:
    for k in keys:
        if k not in allowed:
            raise InputError(f"unknown key for a {kind} limit; valid: {', '.join(sorted(allowed))}", field=k)


def _joints(keys: Mapping[str, Any], kin: ArmKinematics) -> list[int]:
    names = keys.get("joints")
    if names is None:
        return list(range(kin.n))
    if not isinstance(names, (list, tuple)) or not names or not all(isinstance(j, str) for j in names):
        raise InputError(f"must be a non-empty list of joint names, got {names!r}", field="joints")
    for j in names:
        if j not in kin.joint_names:
            raise InputError(f"unknown joint {j!r}; valid joints: {', '.join(kin.joint_names)}", field="joints")
    return [kin.joint_names.index(j) for j in names]


def _per_joint(keys: Mapping[str, Any], key: str, count: int) -> NDArray[np.float64] | None:
    v = keys.get(key)
    if v is None:
        return None
    vals = v if isinstance(v, (list, tuple)) else [v] * count
    if len(vals) != count or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals):
        raise InputError(f"needs a number or {count} numbers (one per joint listed), got {v!r}", field=key)
    arr = np.asarray(vals, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"must be finite, got {v!r}", field=key)
    return arr


def _joint_velocity(keys: Mapping[str, Any], ctx: LimitContext) -> Limit:
    _keys(keys, {"joints", "max"}, "joint-velocity")
    idx = _joints(keys, ctx.kinematics)
    cap = _per_joint(keys, "max", len(idx))
    if cap is None:
        raise InputError("missing: the speed cap in rad/s", field="max")
    return JointVelocityLimit(ctx.kinematics, cap, [ctx.kinematics.joint_names[i] for i in idx])


def _range(keys: Mapping[str, Any], ctx: LimitContext, *, until_failure: bool) -> Limit:
    kind = "artificial" if until_failure else "joint-box"
    _keys(keys, {"joints", "lower", "upper", "max"}, kind)
    kin = ctx.kinematics
    idx = _joints(keys, kin)
    lo, hi = kin.range[:, 0].copy(), kin.range[:, 1].copy()
    vmax = np.asarray(ctx.velocity_limits, dtype=np.float64).copy()
    for key, target in (("lower", lo), ("upper", hi), ("max", vmax)):
        vals = _per_joint(keys, key, len(idx))
        if vals is not None:
            target[idx] = vals
    return RangeLimit(kin, lo, hi, vmax, ctx.limit_gain, until_failure=until_failure)


def _floor(keys: Mapping[str, Any], ctx: LimitContext) -> Limit:
    _keys(keys, {"margin"}, "floor")
    margin = keys.get("margin", 0.01)
    if not isinstance(margin, (int, float)) or isinstance(margin, bool) or not 0 <= margin < 10:
        raise InputError(f"must be a distance in [0, 10) m, got {margin!r}", field="margin")
    lim = FloorLimit.for_model(ctx.kinematics, float(margin))
    if lim is None:
        raise InputError("the model has no geom named 'floor' that the arm can reach", field="type")
    return lim


def _bounded(keys: Mapping[str, Any], key: str, default: float, unit: str, *, zero: bool) -> float:
    """``keys[key]`` (else ``default``): a number in ``[0, 10)`` (``zero``) or ``(0, 10)``."""
    v = keys.get(key, default)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < 10 and (zero or v > 0)
    if not ok:
        raise InputError(f"must be a number in {'[' if zero else '('}0, 10) {unit}, got {v!r}", field=key)
    return float(v)


def _obstacles(keys: Mapping[str, Any], ctx: LimitContext) -> Limit:
    _keys(keys, {"margin", "influence", "approach_speed"}, "obstacles")
    lim = ObstacleLimit(
        ctx.kinematics,
        margin=_bounded(keys, "margin", DEFAULT_MARGIN, "m", zero=True),
        influence=_bounded(keys, "influence", DEFAULT_INFLUENCE, "m", zero=False),
        approach_speed=_bounded(keys, "approach_speed", DEFAULT_APPROACH_SPEED, "m/s", zero=False),
    )
    if not lim.pairs.arm.size:
        raise InputError("the model has no [[obstacles]] (geoms named ftcontrol_obstacle_*) to keep clear of", field="type")
    return lim


register_limit("joint-velocity", _joint_velocity)
register_limit("joint-box", lambda keys, ctx: _range(keys, ctx, until_failure=False))
register_limit("artificial", lambda keys, ctx: _range(keys, ctx, until_failure=True))
register_limit("floor", _floor)
register_limit("obstacles", _obstacles)

LIMITS: tuple[str, ...] = tuple(_REGISTRY)
"""Names of the shipped limit types (see :func:`limit_names` for user ones too)."""


def make_limit(declaration: Mapping[str, Any], context: LimitContext) -> Limit:
    """The limit a declaration (``{"type": name, ...keys}``) describes.

    Raises:
        InputError: unknown type (the message lists the valid ones) or a bad key (``field``
            names it).
    """
    if not isinstance(declaration, Mapping):
        raise InputError(f"a limit declaration is a table with a type, got {declaration!r}", field="type")
    kind = declaration.get("type")
    if kind not in _REGISTRY:
        raise InputError(f"unknown limit type {kind!r}; valid: {', '.join(_REGISTRY)}", field="type")
    keys = {k: v for k, v in declaration.items() if k != "type"}
    return _REGISTRY[str(kind)](keys, context)


def make_limits(declarations: Sequence[Mapping[str, Any]], context: LimitContext) -> list[Limit]:
    """:func:`make_limit` of each declaration (errors name the declaration's key)."""
    return [make_limit(d, context) for d in declarations]
