"""Scenario files: TOML, validated with pydantic; errors name the file and the field.

A scenario says which arm, which task, which path, which controller and which failures::

    name = "iiwa-pose-circle"          # optional (default: the file's stem)
    description = "..."                # optional
    seed = 0                           # seeds the start-pose noise (campaigns)

    [model]
    path = "../models/kuka_iiwa14.xml" # relative to this file
    site = "ee"
    task = "pose"                      # pose | position | planar-xy | "x,y,rz" | [0, 1, 5]
    # scale = 1.3                      # L in metres (default: the arm's reach)

    [path]
    type = "circle"                    # hold | line | circle | figure-eight | waypoints
    duration = 8.0                     # s; more keys per type (see ftcontrol.sim.path_specs)
    radius = 0.12
    normal = [0, 0, 1]
    tolerance = 0.005                  # m, decides task_completed (default 5 mm)
    orientation_tolerance = 0.05       # rad (default)
    settle = 0.5                       # s simulated after the path ends (default)

    [controller]
    strategy = "relative-maximin"      # see ftcontrol.control.strategies.STRATEGIES
    rate = 100.0                       # Hz
    solver = "daqp"                    # daqp | osqp
    # gain, position_gain, orientation_gain, softmin_beta, weights, limit_gain,
    # slack_weight, damping, floor_avoidance, floor_margin, velocity_limits

    [initial]
    mode = "keyframe"                  # q | keyframe | optimize
    key = "home"                       # keyframe name (default: the model's first)
    # q = [0, 0.5, ...]                # with mode = "q" (or mode omitted)
    # optimize_from = "keyframe"       # start of the self-motion for mode = "optimize"
    # optimize_time = 3.0              # s of self-motion
    # noise = 0.0                      # rad, std of a seeded perturbation of the start q

    [[failures]]
    joint = "j4"
    time = 3.0                         # s, within [0, duration + settle)
    mode = "locked"
    detection_delay = 0.0              # s

    [[limits]]                         # more limits (ftcontrol.control.limits.registry)
    type = "joint-velocity"
    joints = ["j2", "j4"]              # default: every arm joint
    max = 0.5                          # rad/s

    [[obstacles]]                      # static obstacles (ftcontrol.sim.obstacles), kept clear
    type = "sphere"                    # sphere | box | capsule
    position = [0.5, 0.2, 0.0]         # m
    radius = 0.1                       # m
    [model_error]                      # the controller's model off (ftcontrol.sim.model_error)
    length = 0.03                      # relative std of the link lengths
    mass = 0.05                        # relative std of the masses
    seed = 0
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from ftcontrol.control.config import ControllerConfig
from ftcontrol.errors import InputError, ScenarioError
from ftcontrol.resources import default_scenario, scenario_dir
from ftcontrol.sim.obstacles import ObstacleSpec
from ftcontrol.sim.model_error import ModelErrorSection
from ftcontrol.sim.path_specs import PathSpec
from ftcontrol.validation import first_error

__all__ = ["Scenario", "load_scenario", "default_scenario_path", "SCENARIO_DIR"]

SCENARIO_DIR: Path = scenario_dir()
"""The shipped scenarios' folder (see :mod:`ftcontrol.resources`)."""


MIN_SCALE, MAX_SCALE = 1e-3, 1e3
"""The range of a length scale L (m): ``[model].scale`` and ``analyze --scale``."""


def _finite(v: Any, info: Any) -> Any:
    vals = v if isinstance(v, (list, tuple)) else [v]
    for x in vals:
        if isinstance(x, float) and not math.isfinite(x):
            raise ValueError("must be a finite number (got NaN or infinity)")
    return v


def _printable(v: Any, info: Any) -> Any:
    """A name or path without control characters (a NUL, a newline: never a valid file or
    MJCF name, and they would break the one-line error messages)."""
    for x in v if isinstance(v, (list, tuple)) else [v]:
        if isinstance(x, str) and any(ord(c) < 32 or ord(c) == 127 for c in x):
            raise ValueError(f"must not contain control characters (NUL, newline, tab...), got {x!r}")
    return v


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelSection(_Strict):
    """``[model]``: the arm."""

    path: str = Field(description="MuJoCo MJCF or URDF file of the arm, relative to the scenario file, or a "
                      "package://NAME/... URI (ROS_PACKAGE_PATH, AMENT_PREFIX_PATH, pip-installed description packages)")
    site: str = Field(default="ee", description="end-effector site name, or a body (URDF link) name when the model "
                      "has no site of that name")
    task: str | list[int | str] = Field(
        default="pose",
        description='task coordinates: "pose", "position", "planar-xy", a comma list such as "x,y,rz", '
        "or a list of indices/names of (x, y, z, rx, ry, rz)",
    )
    scale: float | None = Field(
        default=None, ge=MIN_SCALE, le=MAX_SCALE, description="length L in metres scaling the measures (default: the arm's reach)"
    )
    joints: list[str] | None = Field(default=None, description="arm joint names (default: every hinge/slide joint)")
    fix_base: bool = Field(
        default=False, description="hold a floating base: the free joints above the site are welded where the first "
        "keyframe (else the model's reference pose) puts them; without it such a model is refused",
    )

    _fin = field_validator("scale")(_finite)
    _names = field_validator("path", "site", "task", "joints")(_printable)


class InitialSection(_Strict):
    """``[initial]``: the start configuration."""

    mode: Literal["q", "keyframe", "optimize"] | None = Field(
        default=None,
        description='start configuration: "q" (given), "keyframe" (the model\'s), "optimize" (self-motion '
        'from one of these first); default "q" when q is given, else "keyframe"',
    )
    q: list[float] | None = Field(default=None, description="start joint angles in rad, one per arm joint")
    key: str | None = Field(default=None, description="keyframe name (default: the model's first keyframe)")
    optimize_from: Literal["q", "keyframe"] | None = Field(
        default=None, description='start of the self-motion with mode = "optimize" (default: q if given)'
    )
    optimize_time: float = Field(default=3.0, gt=0, le=600, description="seconds of self-motion with mode = \"optimize\"")
    optimize_search: Literal["global", "local"] = Field(
        default="global",
        description='with mode = "optimize": "global" searches the whole self-motion manifold of the start pose '
        "(sampled starts, each polished by the controller's ascent) for the strategy's best measure; "
        '"local" climbs from the start alone (the nearest local maximum)',
    )
    optimize_starts: int = Field(
        default=24, ge=1, le=1000, description='configurations sampled by optimize_search = "global" (seeded by `seed`)'
    )
    noise: float = Field(
        default=0.0, ge=0, le=math.pi, description="rad, standard deviation of a perturbation of the start q seeded by `seed`"
    )

    _fin = field_validator("q", "optimize_time", "noise")(_finite)
    _names = field_validator("key")(_printable)

    @model_validator(mode="after")
    def _check(self) -> InitialSection:
        mode = self.resolved_mode
        if mode == "q" and self.q is None:
            raise ValueError("mode 'q' needs q = [...]")
        if self.optimize_from == "q" and self.q is None:
            raise ValueError("optimize_from = 'q' needs q = [...]")
        return self

    @property
    def resolved_mode(self) -> str:
        """``mode``, defaulting to ``q`` when ``q`` is given, else ``keyframe``."""
        if self.mode is not None:
            return self.mode
        return "q" if self.q is not None else "keyframe"


class FailureSection(_Strict):
    """One ``[[failures]]`` entry: a joint that fails at ``time`` (locked or free-swinging)."""

    joint: str = Field(description="name of the joint that fails")
    time: float = Field(ge=0, le=90_000, description="failure time in seconds, within [0, duration + settle)")
    mode: Literal["locked", "free"] = Field(
        default="locked",
        description='failure mode: "locked" (the brake holds the joint at once) or "free" (the actuator gives no '
        "torque and the joint swings under gravity and the arm's motion until detection)",
    )
    brake_on_detection: bool = Field(
        default=True,
        description='with mode = "free": on detection the brake locks the joint where it is then (true) or it '
        "stays passive and the controller treats its motion as a disturbance (false)",
    )
    detection_delay: float = Field(
        default=0.0, ge=0, le=3_600, description="seconds between the failure and the controller learning of it"
    )

    _fin = field_validator("time", "detection_delay")(_finite)
    _names = field_validator("joint")(_printable)


class LimitSection(BaseModel):
    """One ``[[limits]]`` entry: a limit added to the controller's joint box and floor, by
    registered ``type`` (:mod:`ftcontrol.control.limits.registry`); a user-registered type may
    take keys of its own."""

    model_config = ConfigDict(extra="allow", frozen=True)

    type: str = Field(
        description='limit type: "joint-velocity" (|qdot_i| <= max), "joint-box" (tighter ranges lower/upper and/or '
        'speeds max on the joints listed), "artificial" (the same, until the first failure), "floor" (keep the arm '
        'margin metres above a geom named floor), "obstacles" (keep it margin metres from the [[obstacles]]; added '
        "with the defaults when not listed), or a user-registered type"
    )
    joints: list[str] | None = Field(default=None, description="joint names the limit applies to (default: every arm joint)")
    max: float | list[float] | None = Field(
        default=None, description="rad/s: the speed cap, one value or one per joint listed (joint-velocity: required)"
    )
    lower: float | list[float] | None = Field(default=None, description="rad: lower position bounds, one per joint listed")
    upper: float | list[float] | None = Field(default=None, description="rad: upper position bounds, one per joint listed")
    margin: float | None = Field(default=None, ge=0, le=10, description="m: the floor or obstacle limit's minimum distance "
                                 "(default 0.01 floor, 0.02 obstacles)")
    influence: float | None = Field(default=None, gt=0, le=10, description="m: the obstacle limit acts within margin + "
                                    "influence of an obstacle (default 0.1)")
    approach_speed: float | None = Field(default=None, gt=0, le=10, description="m/s: the obstacle limit's approach speed "
                                         "allowed at the influence distance (default 0.5)")

    _fin = field_validator("max", "lower", "upper", "margin", "influence", "approach_speed")(_finite)

    @field_validator("max", mode="before")
    @classmethod
    def _speeds(cls, v: Any) -> Any:  # one message for a bad type or sign (a list with Field(gt=0) was a TypeError)
        vals = v if isinstance(v, list) else [v]
        if v is not None and not (vals and all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in vals)):
            raise ValueError(f"must be a speed > 0 (rad/s) or a list of them, got {v!r}")
        return v

    @field_validator("type")
    @classmethod
    def _known(cls, v: str) -> str:
        from ftcontrol.control.limits import limit_names

        if v not in limit_names():
            raise ValueError(f"unknown limit type {v!r}; valid: {', '.join(limit_names())}")
        return v

    def declaration(self) -> dict[str, Any]:
        """The entry as a limit declaration (``type`` and the keys set) for
        :func:`~ftcontrol.control.limits.make_limit`."""
        return self.model_dump(exclude_none=True)


class Scenario(_Strict):
    """A validated scenario. ``source`` is the file it came from; ``model.path`` is
    resolved relative to it by :attr:`model_path`."""

    name: str | None = Field(
        default=None, min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_+=@-][A-Za-z0-9._+=@-]*$",
        description="scenario name, a label used as a folder name (letters, digits and ._+=@-, not starting "
        "with a dot; default: the file's stem)",
    )
    description: str = Field(default="", description="free text")
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description="seed of the start-pose noise (campaigns vary it)")
    model: ModelSection = Field(description="the arm")
    path: PathSpec = Field(description="the end-effector target path, by type")
    controller: ControllerConfig = Field(default=ControllerConfig(), description="controller parameters")
    initial: InitialSection = Field(default=InitialSection(), description="the start configuration")
    failures: list[FailureSection] = Field(default=[], description="locked-joint failures")
    limits: list[LimitSection] = Field(default=[], description="limits added to the controller's joint box and floor")
    obstacles: list[ObstacleSpec] = Field(
        default=[], max_length=1000, description="static obstacles (sphere, box, capsule) added to the model and kept clear by "
        "the obstacle limit (its margin and gains: a [[limits]] entry of type obstacles)",
    )
    model_error: ModelErrorSection | None = Field(
        default=None, description="the controller's model off in link lengths and masses (ftcontrol.sim.model_error)")
    source: str = Field(default="<scenario>", exclude=True)

    @model_validator(mode="after")
    def _duration_given(self) -> Scenario:
        if self.path.duration is None:  # only waypoints may omit it, and not in a scenario file
            raise InputError("missing required key", field="path.duration")
        return self

    @property
    def model_path(self) -> Path:
        """``[model].path`` resolved against the scenario file's folder; a ``package://NAME/...``
        URI is resolved the ROS way (:func:`ftcontrol.core.urdf.resolve_uri`)."""
        if self.model.path.startswith("package://"):
            from ftcontrol.core.urdf import resolve_uri

            try:
                return resolve_uri(self.model.path, Path("."), source=self.source)
            except InputError as exc:
                raise ScenarioError(exc.detail, source=self.source, field="[model].path") from None
        p = Path(self.model.path)
        if not p.is_absolute() and self.source not in ("<scenario>",):
            p = Path(os.path.realpath(self.source)).parent / p
        return Path(os.path.realpath(p))  # a symbolic link loop stays a (non-existent) path

    @property
    def display_name(self) -> str:
        """``name`` or the scenario file's stem."""
        return self.name or Path(self.source).stem

    @property
    def tolerance(self) -> float:
        """Position tolerance (m) deciding ``task_completed`` (default 5 mm)."""
        return float(self.path.tolerance)

    @property
    def orientation_tolerance(self) -> float:
        """Orientation tolerance (rad) deciding ``task_completed`` (default 0.05 rad)."""
        return float(self.path.orientation_tolerance)

    @property
    def settle(self) -> float:
        """Simulated time after the path ends (s, default 0.5)."""
        return float(self.path.settle)

    @property
    def recovery_window(self) -> float:
        """Seconds after each failure's detection excluded from the post-recovery figures."""
        return float(self.path.recovery_window)

    @property
    def duration(self) -> float:
        """Path duration (s)."""
        return self.path.resolved_duration

    @property
    def end_time(self) -> float:
        """Total simulated time: duration + settle."""
        return self.duration + self.settle

    def path_spec(self) -> dict[str, Any]:
        """The ``[path]`` table without the evaluation keys (and without unset optional keys),
        for :func:`ftcontrol.sim.path_specs.make_path`."""
        return self.path.model_dump(exclude={"tolerance", "orientation_tolerance", "settle", "recovery_window"}, exclude_none=True)

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with top-level fields replaced (e.g. ``failures=[...]``, ``seed=3``)."""
        data = self.model_dump()
        data.update(changes)
        return Scenario.model_validate({**data, "source": self.source})

    def with_strategy(self, strategy: str) -> Scenario:
        """A copy using another strategy."""
        ctrl = self.controller.model_dump()
        ctrl["strategy"] = strategy
        return self.with_overrides(controller=ctrl)


def _loc(loc: tuple[int | str, ...]) -> str:
    if not loc:
        return "(top level)"
    out = ""
    head, *rest = loc
    if isinstance(head, str) and head in ("model", "path", "controller", "initial", "model_error"):
        out = f"[{head}]"
    elif head in ("failures", "limits", "obstacles"):
        if rest and isinstance(rest[0], int):
            out = f"[[{head}]] #{int(rest[0]) + 1}"
            rest = rest[1:]
        else:
            out = f"[[{head}]]"
    else:
        out = str(head)
        return out + "".join(f"[{r}]" if isinstance(r, int) else f".{r}" for r in rest)
    for r in rest:
        out += f"[{r}]" if isinstance(r, int) else f".{r}"
    return out


def scenario_from_dict(data: dict[str, Any], source: str = "<scenario>", *, strict: bool = False) -> Scenario:
    """Validate a scenario mapping; ``strict``: no coercion between types (a string is not a
    number or a boolean: ``seed = "0"``, ``brake_on_detection = "no"`` are refused; an
    integer is still a valid float), as for a TOML file, whose values are typed.

    Raises:
        ScenarioError: one line naming the file and the first invalid field.
    """
    if strict and isinstance(data.get("controller"), dict):
        _strict_table(ControllerConfig, data["controller"], "[controller]", source)
    try:
        return Scenario.model_validate({**data, "source": source}, strict=strict)
    except ValidationError as exc:
        loc, msg = first_error(exc, Scenario)
        raise ScenarioError(msg, source=source, field=_loc(loc)) from None


def _strict_table(model: type[BaseModel], table: dict[str, Any], name: str, source: str) -> None:
    """The values of ``table`` checked against the types of ``model``'s fields without
    coercion (for a model whose own ``__init__`` validates, which strict validation of the
    enclosing model does not reach); a TOML array stands for a tuple."""
    for key, value in table.items():
        f = model.model_fields.get(key)
        if f is None or f.annotation is None:
            continue  # an unknown key: the model's own error says which keys are allowed
        try:
            TypeAdapter(f.annotation).validate_python(tuple(value) if isinstance(value, list) else value, strict=True)
        except ValidationError as exc:
            _, msg = first_error(exc)
            raise ScenarioError(msg, source=source, field=f"{name}.{key}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Values keep their TOML types (:func:`scenario_from_dict` with ``strict=True``).

    Raises:
        ScenarioError: missing file, TOML syntax error, or an invalid field.
    """
    p = Path(path)
    if not p.is_file():
        raise ScenarioError("scenario file does not exist", source=str(path))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source=str(path)) from None
    return scenario_from_dict(data, source=str(path), strict=True)


def default_scenario_path() -> Path:
    """The default scenario, the shipped ``iiwa_pose_circle.toml`` (see :mod:`ftcontrol.resources`)."""
    return default_scenario()
