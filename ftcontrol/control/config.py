"""The controller's configuration: one pydantic model, used as the scenario file's
``[controller]`` table and by the library alike.

Every field is validated at construction (finite numbers only, ranges below); building a
:class:`ControllerConfig` with a bad value raises :class:`ConfigError` naming the field,
the value and the allowed range, while a scenario file reports the same problem with the
file name and ``[controller].<field>``.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ftcontrol.control.strategies.registry import get_strategy
from ftcontrol.errors import InputError
from ftcontrol.validation import first_error

__all__ = ["SOLVERS", "ConfigError", "ControllerConfig", "valid_solvers"]

SOLVERS: tuple[str, ...] = ("daqp", "osqp")
"""The QP backends the controller has tuned paths for (``daqp`` is the default, called
directly on the fast path; ``osqp`` is kept warm across steps). Any other backend that
qpsolvers finds installed (``qpsolvers.available_solvers``) is accepted too and called
through qpsolvers with its default settings."""


def valid_solvers() -> tuple[str, ...]:
    """:data:`SOLVERS` and every other qpsolvers backend installed here."""
    import qpsolvers

    return SOLVERS + tuple(sorted(set(qpsolvers.available_solvers) - set(SOLVERS)))


class ConfigError(InputError):
    """A controller parameter is invalid (``field`` names it)."""


class ControllerConfig(BaseModel):
    """Controller parameters (``[controller]`` in a scenario file).

    Attributes:
        strategy: redundancy-resolution strategy name (see
            :data:`ftcontrol.control.strategies.STRATEGIES`).
        rate: control rate in Hz (> 0).
        solver: QP backend: ``daqp`` (default, dense active set, called directly),
            ``osqp`` (one :class:`~ftcontrol.control.solvers.WarmOSQP` solver kept warm
            across steps: factorisation and iterates reused), or any other backend
            qpsolvers finds installed (through qpsolvers).
        position_gain: ``K_p`` in 1/s on the position error (>= 0).
        orientation_gain: ``K_o`` in 1/s on the orientation error (>= 0).
        gain: ``k``, secondary-objective gain (rad/s per unit gradient, >= 0).
        secondary_speed: cap (rad/s, > 0) on the joint speed the secondary objective asks
            for: gradient strategies scale ``k g`` down to this norm; epigraph strategies
            bound ``t <= min_i phi_i + secondary_speed * dt * ||g_{i*}||`` (``i*`` the active
            worst case), so self-motion stays slow enough for the arm's dynamics to follow.
        softmin_beta: sharpness ``beta`` (> 0) of the soft-min.
        weights: per-joint weights ``a_i >= 0`` (weighted strategies); None = all 1.
        limit_gain: position-limit gain in (0, 1] (mink's ConfigurationLimit gain).
        slack_weight: ``rho`` (> 0), the penalty of the task residual in the fallback QP.
        damping: ``lambda`` (>= 0), velocity damping in the fallback QP.
        floor_avoidance: keep the arm's geoms above a geom named ``floor`` (mink
            CollisionAvoidanceLimit) when the model has one.
        floor_margin: minimum distance to the floor (m, >= 0).
        velocity_limits: joint speed limits in rad/s (> 0): one value for every joint, one
            per joint, or None for the model's ``velocity_limits`` custom numeric (else
            1.5 rad/s). The simulation resolves it against the arm.
        ft_secondary: with ``strategy = "ft-limits"``, the secondary objective run inside the
            certified artificial joint limits; with ``"ft-plan"``, the one it recovers with
            after a failure (any other registered strategy; default None: ``min-norm`` for
            ``ft-limits``, ``relative-maximin`` for ``ft-plan``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    strategy: str = "relative-maximin"
    rate: float = Field(default=100.0, ge=1.0, le=10_000.0)  # Hz: a real arm's control rates
    solver: str = "daqp"
    position_gain: float = Field(default=20.0, ge=0)
    orientation_gain: float = Field(default=20.0, ge=0)
    gain: float = Field(default=5.0, ge=0)
    secondary_speed: float = Field(default=0.5, gt=0)
    softmin_beta: float = Field(default=20.0, gt=0)
    weights: tuple[float, ...] | None = None
    limit_gain: float = Field(default=0.5, gt=0, le=1)
    slack_weight: float = Field(default=1e4, gt=0)
    damping: float = Field(default=1e-3, ge=0)
    floor_avoidance: bool = True
    floor_margin: float = Field(default=0.01, ge=0)
    velocity_limits: tuple[float, ...] | float | None = None
    ft_secondary: str | None = None

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            loc, msg = first_error(exc, ControllerConfig)
            raise ConfigError(msg, field=".".join(str(x) for x in loc) or None) from None

    @field_validator("strategy")
    @classmethod
    def _strategy(cls, v: str) -> str:
        try:
            get_strategy(v)
        except InputError as exc:
            raise ValueError(exc.detail) from None
        return v

    @field_validator("ft_secondary")
    @classmethod
    def _ft_secondary(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            get_strategy(v, field="ft_secondary")
        except InputError as exc:
            raise ValueError(exc.detail) from None
        if get_strategy(v).cls is None:  # a factory (ft-limits): not one objective
            raise ValueError(f"{v} sets up more than an objective and cannot be the secondary objective")
        return v

    @field_validator("solver")
    @classmethod
    def _solver(cls, v: str) -> str:
        valid = valid_solvers()
        if v not in valid:
            raise ValueError(f"unknown solver {v!r}; valid (installed): {', '.join(valid)}")
        return v

    @field_validator("weights")
    @classmethod
    def _weights(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and any(a < 0 for a in v):
            raise ValueError(f"weights must be >= 0, got {list(v)}")
        return v

    @field_validator("velocity_limits")
    @classmethod
    def _vlim(cls, v: tuple[float, ...] | float | None) -> tuple[float, ...] | float | None:
        vals = v if isinstance(v, tuple) else ([] if v is None else [v])
        if any(a <= 0 for a in vals):
            raise ValueError(f"velocity limits must be > 0 rad/s, got {v}")
        return v

    @property
    def dt(self) -> float:
        """Control period in seconds."""
        return 1.0 / self.rate

    def with_changes(self, **changes: Any) -> ControllerConfig:
        """A validated copy with some fields replaced."""
        return ControllerConfig(**{**self.model_dump(), **changes})
