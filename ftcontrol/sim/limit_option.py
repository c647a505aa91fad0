"""The command line's ``--limit`` option: a scenario's ``[[limits]]`` entry written as one
argument, validated by the same model (:class:`~ftcontrol.sim.scenario.LimitSection`) and
built by the same registry (:func:`~ftcontrol.control.limits.make_limit`) as the entry in a
file.

Syntax: ``key=value`` pairs separated by ``,``; a list's items separated by ``;``; a value
that reads as a number is a number (the joint names of ``joints`` stay names, and
``joints`` is always a list)::

    --limit 'type=joint-velocity,max=0.05'                  # every joint, 0.05 rad/s
    --limit 'type=joint-velocity,joints=j1;j3,max=0.05;0.1' # j1 0.05, j3 0.1 rad/s
    --limit 'type=joint-box,joints=j2,lower=-1,upper=1'     # j2 within [-1, 1] rad

is ``[[limits]]`` with ``type = "joint-velocity"``, ``joints = ["j1", "j3"]``, ``max = [0.05,
0.1]``. An error is one line naming the option as written and the field, e.g. ``--limit
type=joint-velocity,max=-1: max: Input should be greater than 0``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import ValidationError

from ftcontrol.errors import InputError
from ftcontrol.sim.scenario import LimitSection, Scenario
from ftcontrol.validation import first_error

__all__ = ["check_limit_options", "parse_limit_option", "with_limit_options"]


def _value(key: str, text: str) -> Any:
    items = [x.strip() for x in text.split(";")]
    if key != "joints":
        vals: list[Any] = []
        for x in items:
            try:
                vals.append(float(x))
            except ValueError:
                vals.append(x)
        items = vals
    return items if len(items) > 1 or key == "joints" else items[0]


def parse_limit_option(text: str) -> LimitSection:
    """The ``[[limits]]`` entry ``text`` writes (module docstring).

    Raises:
        InputError: not ``key=value`` pairs, a key given twice, or an entry that
            :class:`~ftcontrol.sim.scenario.LimitSection` refuses (unknown type, a cap not > 0,
            ...); ``source`` is ``--limit TEXT``, ``field`` the key.
    """
    where = f"--limit {text}"
    data: dict[str, Any] = {}
    for pair in text.split(","):
        key, eq, value = pair.partition("=")
        key = key.strip()
        if not eq or not key or not value.strip():
            raise InputError(f"{pair.strip()!r} is not key=value (e.g. 'type=joint-velocity,max=0.05')", source=where)
        if key in data:
            raise InputError("given twice", source=where, field=key)
        data[key] = _value(key, value)
    try:
        return LimitSection.model_validate(data, strict=True)
    except ValidationError as exc:
        loc, msg = first_error(exc, LimitSection)
        raise InputError(msg, source=where, field=".".join(str(x) for x in loc) or "type") from None


def check_limit_options(sc: Scenario, texts: Sequence[str]) -> list[dict[str, Any]]:
    """The declarations of ``--limit`` texts, each checked as the simulation will build it on
    ``sc``'s arm (joint names, one value per joint listed, a floor to keep off, ...).

    Raises:
        InputError: naming the option as written and the key at fault.
    """
    if not texts:
        return []
    from ftcontrol.control.limits import LimitContext, make_limit
    from ftcontrol.sim.physics import load_arm, velocity_limits

    model, kin, _ = load_arm(sc)
    ctx = LimitContext(kin, velocity_limits(model, kin, sc.controller.velocity_limits, sc.source), sc.controller.limit_gain)
    out = []
    for text in texts:
        decl = parse_limit_option(text).declaration()
        try:
            make_limit(decl, ctx)
        except InputError as exc:
            raise InputError(exc.detail, source=f"--limit {text}", field=exc.field or "type") from None
        out.append(decl)
    return out


def with_limit_options(sc: Scenario, texts: Sequence[str] | None) -> Scenario:
    """``sc`` with the ``--limit`` entries after its own ``[[limits]]`` (``sc`` itself when
    there are none); checked by :func:`check_limit_options`."""
    extra = check_limit_options(sc, texts or ())
    if not extra:
        return sc
    return sc.with_overrides(limits=[*(d.declaration() for d in sc.limits), *extra])
