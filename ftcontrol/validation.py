"""Turning a pydantic :class:`~pydantic.ValidationError` into one line that names the field
and says what was wrong (shared by every pydantic model of ftcontrol)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ValidationError

__all__ = ["first_error"]


def first_error(exc: ValidationError, model: type[BaseModel] | None = None) -> tuple[tuple[int | str, ...], str]:
    """``(loc, message)`` of the first error of ``exc``.

    ``loc`` is the path of the invalid field (pydantic's internal ``function-...`` steps
    removed). An unknown key says so and, when ``model`` is the model whose top-level
    fields the error concerns, lists the allowed keys; a missing key says "missing required
    key"; other messages lose pydantic's "Value error, " prefix. When there is more than
    one problem the message says how many more.
    """
    errors = exc.errors()
    err = errors[0]
    loc = tuple(x for x in err["loc"] if not (isinstance(x, str) and x.startswith("function-")))
    msg = str(err["msg"]).removeprefix("Value error, ")
    inner: Any = err.get("ctx", {}).get("error")
    field = getattr(inner, "field", None)
    if field and hasattr(inner, "detail"):  # an InputError raised by a nested model's constructor
        loc, msg = (*loc, *str(field).split(".")), str(inner.detail)
    elif err["type"] == "extra_forbidden":
        msg = "unknown key"
        if model is not None and len(loc) == 1:
            msg += f"; allowed: {', '.join(model.model_fields)}"
    elif err["type"] == "missing":
        msg = "missing required key"
    elif "input" in err and err["type"] not in ("value_error",):
        msg += f", got {err['input']!r}"
    if len(errors) > 1:
        msg += f" (and {len(errors) - 1} more problem(s))"
    return loc, msg
