"""The typed results schema: :class:`Summary` (``summary.json``) and the flat columns derived
from it (``results.csv``, the comparison table).

One place for every key of a run's results:

* :class:`Summary` and its nested models (frozen pydantic models, ``extra = "forbid"``)
  *produce* ``summary.json`` (:func:`ftcontrol.io.summary.summarize` builds one, its
  :meth:`Summary.dump` is the file's content) and *read* it back (:func:`read_summary`: an
  old or foreign file is a one-line :class:`~ftcontrol.errors.InputError` naming the file and
  the field). Every field states its unit (``json_schema_extra["unit"]``) and, where it has
  one, its sign convention; ``null`` means "not computable" or "not applicable", as each
  field says.
* :data:`RESULT_COLUMNS` lists the summary paths a campaign's ``results.csv`` flattens (each
  path checked against the models when this module is imported); the column names are
  derived from the paths (:func:`flat_name`), never restated, and :func:`flatten` computes a
  row from a summary.
* :func:`field_unit` / :func:`field_description` give a path's unit and text (the headings
  of the tables built from these columns), :func:`summary_json_schema` the JSON Schema and
  :func:`summary_markdown` the reference ``docs/summary_format.md`` is generated from.

Conventions: lengths in metres, angles in radians, times in seconds (simulated time unless
said otherwise), errors are norms (non-negative); no NaN or infinity is ever in a summary
(a value that could not be computed is ``null`` with an entry in ``events``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_serializer
from pydantic.fields import FieldInfo

from ftcontrol.errors import InputError

__all__ = [
    "SUMMARY_FORMAT", "Event", "FailureRecord", "FlatColumn", "LockTransientRecord", "RESULT_COLUMNS", "Summary",
    "Tracking", "TrackingStats", "field_description", "field_info", "field_unit", "flat_name", "flatten",
    "read_summary", "summary_json_schema", "summary_markdown",
]

SUMMARY_FORMAT = "ftcontrol.summary/1"
"""The ``format`` of every ``summary.json`` this schema describes."""

_CONFIG = ConfigDict(extra="forbid", frozen=True)


def _f(description: str, unit: str | None = None, **kw: Any) -> Any:
    """A documented field (``unit``: SI unit, ``"1"`` for dimensionless, None for non-numbers)."""
    extra: dict[str, Any] | None = {"unit": unit} if unit is not None else None
    return Field(description=description, json_schema_extra=extra, **kw)


class TrackingStats(BaseModel):
    """Tracking-error statistics over a set of control steps: the position error is the norm
    of the target minus the site position, the orientation error the angle of the rotation
    between the target and the site frame (``null`` for tasks without orientation, and for
    an empty set of steps)."""

    model_config = _CONFIG

    rms_position: float | None = _f("root-mean-square position error over the steps", "m")
    max_position: float | None = _f("largest position error over the steps", "m")
    rms_orientation: float | None = _f("root-mean-square orientation error over the steps", "rad")
    max_orientation: float | None = _f("largest orientation error over the steps", "rad")


class Tracking(BaseModel):
    """The tracking errors before a failure, after it, and after recovery. Pre-failure steps
    are those with ``t <`` the first failure's time (the whole run without a failure);
    post-failure steps those with ``t >=`` it (the transient before detection included)."""

    model_config = _CONFIG

    pre_failure: TrackingStats = _f("over the steps before the first failure (the whole run without a failure)")
    post_failure: TrackingStats = _f("over the steps from the first failure on (every value null without a failure)")
    post_recovery: TrackingStats | None = _f(
        "over the post-failure steps from recovery_window s after each failure's detection on (null without a "
        "failure; every value null when no step is left after the windows)")


class FailureRecord(BaseModel):
    """One injected failure, as it happened in the physics."""

    model_config = _CONFIG

    joint: str = _f("the failed joint's name")
    time: float = _f("scheduled failure time; the brake engages at the first physics step at or after it", "s")
    detected_time: float = _f("when the controller learnt of it (time + detection delay)", "s")
    mode: Literal["locked", "free"] = _f("locked: braked at once; free: swings unpowered until detected, then braked")
    failure_angle: float | None = _f("the joint angle when it failed", "rad")
    locked_angle: float | None = _f("the angle the brake holds (null: a free joint never braked)", "rad")
    guaranteed: bool | None = _f(
        "with strategy ft-limits: whether this lock is certified, i.e. the first failure of a covered joint locked "
        "inside its certified range [a_i, b_i] exactly (ftcontrol.sim.ft_limits); null without a certificate and "
        "for a free failure before its brake engaged")
    r_at_failure: float | None = _f("relative manipulability r_i of the failed joint just before it locked", "1")
    w_at_failure: float | None = _f("reduced manipulability w_i = r_i w of the failed joint just before it locked",
                                    "1")


class LockTransientRecord(BaseModel):
    """The lock transient: the error peaks inside the recovery windows and the recovery time
    (:mod:`ftcontrol.io.recovery`)."""

    model_config = _CONFIG

    peak_position: float | None = _f("largest position error inside the recovery windows", "m")
    peak_orientation: float | None = _f("largest orientation error inside them (null without orientation)", "rad")
    recovery_time: float | None = _f(
        "from the first failure until the errors are within tolerance for good (null: not within it at the end)", "s")


class Event(BaseModel):
    """A value that could not be computed, or the divergence of the physics."""

    model_config = _CONFIG

    field: str = _f("the summary field (dotted path) left null, or 'physics' for a divergence")
    reason: str = _f("why, in one line")
    time: float | None = _f("divergence only: start of the control period during which MuJoCo warned", "s",
                            default=None)
    warning: str | None = _f("divergence only: MuJoCo's warning text", default=None)

    @model_serializer(mode="wrap")
    def _drop_unset(self, handler: Any) -> dict[str, Any]:
        out: dict[str, Any] = handler(self)
        return {k: v for k, v in out.items() if k in ("field", "reason") or v is not None}


class Summary(BaseModel):
    """A run's ``summary.json`` (``format = "ftcontrol.summary/1"``).

    Written when the run starts (``status = "running"``) and again when it ends; the field
    order is the file's key order. Completion and recovery are the two endpoints of a run:
    ``task_completed`` judges every post-failure step, ``task_recovered`` the steps once the
    recovery window has passed.
    """

    model_config = _CONFIG

    format: Literal["ftcontrol.summary/1"] = _f("the file format and its version")
    scenario: str = _f("the scenario's display name")
    strategy: str = _f("the redundancy-resolution strategy run")
    seed: int = _f("the scenario's seed (start noise)")
    model: str = _f("path of the MJCF model run")
    site: str = _f("the end-effector site")
    task: str = _f("the task space (e.g. position, pose, planar-xy)")
    joints: list[str] = _f("the arm's joints; per-joint lists follow this order")
    scale: float = _f("task length scale L dividing position errors in the Jacobian (characteristic arm length)",
                      "m")
    failures: list[FailureRecord] = _f("the failures injected, in time order (empty: none)")
    tracking: Tracking = _f("tracking errors before and after the failure")
    task_completed: bool = _f(
        "post-failure (whole run without a failure) max position error <= tolerance and, for tasks with "
        "orientation, max orientation error <= orientation_tolerance; false for a run that did not finish")
    tolerance: float = _f("position tolerance of the task", "m")
    orientation_tolerance: float = _f("orientation tolerance (used by tasks with orientation)", "rad")
    min_r_pre_failure: float | None = _f("smallest min_i r_i over the pre-failure steps", "1")
    min_r_at_failure: float | None = _f("min_i r_i at the last step before the first failure (null: no failure)",
                                        "1")
    failed_joint_r_at_failure: float | None = _f(
        "r_i of the first failed joint just before it locked (the smaller one if several lock at that instant)", "1")
    failed_joint_w_at_failure: float | None = _f("w_i of the first failed joint just before it locked", "1")
    final_min_r: float | None = _f("min_i r_i over the joints still working at the last step", "1")
    final_w: float | None = _f("manipulability w of the joints still working at the last step", "1")
    locked_drift_max: float | None = _f(
        "largest |q_i - locked angle| over the locked joints from their lock on (null: no failure)", "rad")
    slack_solves: int = _f("QP solves that needed the task slack (task infeasible at that step)", "1")
    joint_limit_steps: int = _f("control steps with a joint at a limit", "1")
    control_steps: int = _f("control steps run", "1")
    sim_time: float = _f("simulated time run", "s")
    wall_time: float = _f("wall-clock time of the run (machine-dependent)", "s")
    realtime_factor: float | None = _f("sim_time / wall_time (null when wall_time is 0)", "1")
    complete: bool = _f("false if the run was interrupted")
    lock_transient: LockTransientRecord | None = _f("the lock transient (null: no failure)")
    task_recovered: bool | None = _f(
        "the task held once the recovery window has passed: true if task_completed (the post-recovery steps are a "
        "subset of the post-failure steps), else null if no step is left after the windows (the run ended inside a "
        "window with the task lost: not judged), else the task_completed test on post_recovery; false for an "
        "interrupted run; null without a failure")
    recovery_window: float = _f(
        "seconds after each failure's detection excluded from post_recovery ([path].recovery_window, default 0.5)", "s")
    start_measure: float | None = _f(
        "the strategy's measure at the start configuration, in the strategy's own units (null: it has none)")
    max_joint_speed: list[float] | None = _f(
        "per joint (order of joints), the largest |qdot_i| over the run's physics steps (null: no step run)", "rad/s")
    status: Literal["running", "complete", "interrupted", "diverged", "failed"] = _f(
        "running (written at the start), complete, interrupted, diverged (MuJoCo found the physics unstable; the run "
        "ended there) or failed (then error says why)")
    events: list[Event] = _f("each value that could not be computed (left null), and a divergence")
    warnings: list[str] = _f(
        "the task was infeasible before any failure (a start in contact, slack solves before the first failure), "
        "one line each saying why (ftcontrol.sim.feasibility)", default_factory=list)
    error: str | None = _f("status failed only: the exception, one line (absent otherwise)", default=None)

    @model_serializer(mode="wrap")
    def _drop_error(self, handler: Any) -> dict[str, Any]:
        out: dict[str, Any] = handler(self)
        if out.get("error") is None:
            out.pop("error", None)
        return out

    def dump(self) -> dict[str, Any]:
        """The ``summary.json`` content (plain JSON types, the file's key order)."""
        out: dict[str, Any] = self.model_dump(mode="json")
        return out


# ---------------------------------------------------------------------------- reading
def _loc(loc: Sequence[int | str]) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def read_summary(path: str | Path) -> Summary:
    """A ``summary.json`` read back and validated.

    Raises:
        InputError: the file is unreadable, not JSON, of another format or version, or a
        field is missing, unknown or of the wrong type (one line: the file, the field, what).
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", source=str(p)) from None
    except ValueError as exc:
        raise InputError(f"not JSON ({exc})", source=str(p)) from None
    if not isinstance(data, dict):
        raise InputError("not a JSON object", source=str(p), field="(top level)")
    if data.get("format") != SUMMARY_FORMAT:
        raise InputError(f"is {data.get('format')!r}, expected {SUMMARY_FORMAT!r} (an old or foreign summary)",
                         source=str(p), field="format")
    try:
        return Summary.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        kind = {"missing": "missing", "extra_forbidden": "unknown field"}.get(err["type"], err["msg"])
        raise InputError(kind + ("" if len(exc.errors()) == 1 else f" (and {len(exc.errors()) - 1} more)"),
                         source=str(p), field=_loc(err["loc"])) from None


# ---------------------------------------------------------------------------- paths
def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for a in getattr(annotation, "__args__", ()):
        m = _model_of(a)
        if m is not None:
            return m
    return None


def field_info(path: str) -> FieldInfo:
    """The schema field of a dotted path (``tracking.pre_failure.max_position``; a list's
    entries by ``[]``: ``failures[].guaranteed``, ``failures[0].locked_angle``).

    Raises:
        KeyError: no such field in :class:`Summary`.
    """
    model: type[BaseModel] | None = Summary
    info: FieldInfo | None = None
    for part in path.split("."):
        name = part.split("[", 1)[0]
        if model is None or name not in model.model_fields:
            raise KeyError(f"{path}: no field {name!r} in the summary schema")
        info = model.model_fields[name]
        model = _model_of(info.annotation)
    assert info is not None
    return info


def field_unit(path: str) -> str | None:
    """The unit of a path's field (``"m"``, ``"rad"``, ``"s"``, ``"1"``; None: not a quantity)."""
    extra = field_info(path).json_schema_extra
    return extra.get("unit") if isinstance(extra, dict) else None  # type: ignore[return-value]


def field_description(path: str) -> str:
    """The description of a path's field."""
    return field_info(path).description or ""


_PHASES = {"pre_failure": "pre_", "post_failure": "post_", "post_recovery": "post_recovery_"}


def flat_name(path: str) -> str:
    """The flat (``results.csv``) name of a summary path: ``tracking.<phase>.<stat>`` ->
    ``pre_<stat>`` / ``post_<stat>`` / ``post_recovery_<stat>``, ``lock_transient.peak_<x>``
    -> ``lock_peak_<x>``, ``lock_transient.recovery_time`` -> ``recovery_time``, a list
    entry's field (``failures[0].locked_angle``) -> its name; top-level names are kept."""
    parts = [p.split("[", 1)[0] for p in path.split(".")]
    if parts[0] == "tracking" and len(parts) == 3:
        return _PHASES[parts[1]] + parts[2]
    if parts[0] == "lock_transient" and len(parts) == 2:
        return parts[1] if parts[1] == "recovery_time" else "lock_" + parts[1]
    return parts[-1]


class FlatColumn(NamedTuple):
    """One ``results.csv`` metric: its name (:func:`flat_name` of ``path``) and summary path.
    ``failures[0].x`` is the first failure's ``x``; ``failures[].guaranteed`` is true when every
    failure is guaranteed, false when one is not, null without a failure or a certificate."""

    name: str
    path: str


def _expand(paths: Sequence[str]) -> tuple[FlatColumn, ...]:
    """``a.*`` expanded to every field of ``a``'s model, in schema order; each path checked."""
    out = []
    for p in paths:
        if p.endswith(".*"):
            model = _model_of(field_info(p[:-2]).annotation)
            assert model is not None, p
            out += [FlatColumn(flat_name(f"{p[:-2]}.{k}"), f"{p[:-2]}.{k}") for k in model.model_fields]
        else:
            field_info(p)
            out.append(FlatColumn(flat_name(p), p))
    names = [c.name for c in out]
    assert len(set(names)) == len(names), "flat names collide"
    return tuple(out)


RESULT_COLUMNS: tuple[FlatColumn, ...] = _expand((
    "task_completed", "failures[].guaranteed", "failures[0].failure_angle", "failures[0].locked_angle",
    "tracking.pre_failure.*", "tracking.post_failure.*",
    "task_recovered", "tracking.post_recovery.*", "lock_transient.*", "start_measure",
    "min_r_pre_failure", "min_r_at_failure", "failed_joint_r_at_failure", "failed_joint_w_at_failure",
    "final_min_r", "final_w", "locked_drift_max",
    "slack_solves", "joint_limit_steps", "control_steps",
    "tolerance", "orientation_tolerance", "scale",
    "sim_time", "wall_time", "realtime_factor", "complete",
))
"""The summary's metrics in a campaign's ``results.csv``, in column order (names derived)."""


def value_at(summary: Mapping[str, Any], path: str) -> Any:
    """The value of ``path`` in a summary dictionary (None where a part is missing or null;
    see :class:`FlatColumn` for ``failures[0]`` and ``failures[]``)."""
    cur: Any = summary
    parts = path.split(".")
    for n, part in enumerate(parts):
        name, _, index = part.partition("[")
        cur = cur.get(name) if isinstance(cur, Mapping) else None
        if cur is None:
            return None
        if index == "]":  # every entry: the conjunction of a boolean field
            vals = [value_at(e, ".".join(parts[n + 1:])) for e in cur]
            return None if not vals or all(v is None for v in vals) else all(v is True for v in vals)
        if index:
            k = int(index.rstrip("]"))
            cur = cur[k] if len(cur) > k else None
    return cur


def flatten(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The :data:`RESULT_COLUMNS` of a summary dictionary (a partial one too: missing values
    are None), keyed by their flat names."""
    return {c.name: value_at(summary, c.path) for c in RESULT_COLUMNS}


# ---------------------------------------------------------------------------- documentation
def summary_json_schema() -> dict[str, Any]:
    """The JSON Schema of ``summary.json`` (:meth:`Summary.model_json_schema`: what
    :func:`read_summary` accepts)."""
    return Summary.model_json_schema()


def _type_text(prop: Mapping[str, Any]) -> str:
    if "$ref" in prop:
        return f"object ([{prop['$ref'].rsplit('/', 1)[-1]}](#{prop['$ref'].rsplit('/', 1)[-1].lower()}))"
    if "const" in prop:
        return f"`{json.dumps(prop['const'])}`"
    if "enum" in prop:
        return " \\| ".join(f"`{json.dumps(v)}`" for v in prop["enum"])
    if "anyOf" in prop:
        parts = [_type_text(p) for p in prop["anyOf"]]
        return " \\| ".join(parts)
    t = prop.get("type", "any")
    if t == "array":
        return f"list of {_type_text(prop.get('items', {}))}"
    return {"number": "float", "integer": "int", "string": "string", "boolean": "bool", "null": "null"}.get(t, str(t))


def _rows(sub: Mapping[str, Any]) -> list[str]:
    rows = ["| key | type | unit | description |", "|---|---|---|---|"]
    for key, prop in sub.get("properties", {}).items():
        desc = " ".join(str(prop.get("description", "")).split()).replace("|", "\\|").replace("``", "`")
        unit = prop.get("unit", "")
        rows.append(f"| `{key}` | {_type_text(prop)} | {unit} | {desc} |")
    return rows


def summary_markdown() -> str:
    """The summary format reference (Markdown): one table per model of the schema, the
    ``results.csv`` columns derived from it, generated from :func:`summary_json_schema`."""
    schema = summary_json_schema()
    defs = schema.get("$defs", {})
    intro = " ".join(" ".join((Summary.__doc__ or "").split("\n\n")[:2]).split()).replace("``", "`")
    lines = [
        "# The run summary format (`summary.json`)", "",
        "<!-- generated by ftcontrol.io.summary_schema.summary_markdown(); do not edit: run "
        "`python -m ftcontrol.io.summary_schema > docs/summary_format.md` -->", "",
        intro, "",
        "Conventions: " + " ".join((__doc__ or "").split("Conventions:", 1)[1].split()).replace("``", "`")
        + " Unit `1`: dimensionless, or a count.", "",
        "Reading one back: `ftcontrol.io.summary_schema.read_summary(path)` returns the typed `Summary` or raises "
        "a one-line error naming the file and the field (an old or foreign file included).", "",
        "## Summary", "", *_rows(schema), "",
    ]
    for name in ("Tracking", "TrackingStats", "FailureRecord", "LockTransientRecord", "Event"):
        sub = defs[name]
        text = " ".join(str(sub.get("description", "")).split()).replace("``", "`")
        lines += [f"## {name}", "", re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text), "", *_rows(sub), ""]
    lines += ["## Campaign columns (`results.csv`)", "",
              "After the cell's coordinates, a campaign's `results.csv` has one column per summary value below "
              "(empty cell: null), in this order, named from the summary path:", "",
              "| column | summary path | unit |", "|---|---|---|"]
    lines += [f"| `{c.name}` | `{c.path}` | {field_unit(c.path) or ''} |" for c in RESULT_COLUMNS]
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":  # python -m ftcontrol.io.summary_schema > docs/summary_format.md
    print(summary_markdown(), end="")
