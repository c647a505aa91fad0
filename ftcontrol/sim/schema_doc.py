"""The scenario file's JSON Schema and a Markdown reference generated from it (``ftcontrol
schema [--markdown]``; the documentation's scenario reference, ``docs/_generated/scenario_schema.md``,
is written from :func:`schema_markdown` by ``docs/conf.py`` when the pages are built)."""

from __future__ import annotations

import inspect
import json
import re
from typing import Any

from pydantic import BaseModel

from ftcontrol.sim.scenario import Scenario

__all__ = ["scenario_json_schema", "schema_markdown"]


def _docstring_attributes(model: type[BaseModel]) -> dict[str, str]:
    """``{name: text}`` of a Google-style ``Attributes:`` section (one-line-joined)."""
    doc = inspect.getdoc(model) or ""
    if "Attributes:" not in doc:
        return {}
    out: dict[str, str] = {}
    name = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        m = re.match(r"^    (\w+): (.*)$", line)
        if m:
            name, out[m[1]] = m[1], m[2].strip()
        elif line.startswith("        ") and name:
            out[name] += " " + line.strip()
        elif line.strip() and not line.startswith(" "):
            break
    return {k: v.replace("``", "`") for k, v in out.items()}


def _models(model: type[BaseModel]) -> dict[str, type[BaseModel]]:
    """Every pydantic model reachable from ``model``'s fields, by class name."""
    found: dict[str, type[BaseModel]] = {}
    todo: list[Any] = [model]
    while todo:
        tp = todo.pop()
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if tp.__name__ in found:
                continue
            found[tp.__name__] = tp
            todo += [f.annotation for f in tp.model_fields.values()]
        else:
            todo += list(getattr(tp, "__args__", ()))
    return found


def scenario_json_schema() -> dict[str, Any]:
    """JSON Schema of a scenario file (:class:`~ftcontrol.sim.scenario.Scenario`, without the
    internal ``source`` field). Fields without a ``description`` get the one of their
    model's docstring ``Attributes:`` section."""
    schema = Scenario.model_json_schema()
    schema["properties"].pop("source", None)
    models = _models(Scenario)
    for name, sub in schema.get("$defs", {}).items():
        docs = _docstring_attributes(models[name]) if name in models else {}
        for key, prop in sub.get("properties", {}).items():
            if "description" not in prop and key in docs:
                prop["description"] = docs[key]
    return schema


# --------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------


def _ref_name(ref: str) -> str:
    return ref.rsplit("/", 1)[-1]


def _type(prop: dict[str, Any]) -> str:
    if "$ref" in prop:
        return "table"
    if "oneOf" in prop:
        return "table (one per `type`)"
    if "const" in prop:
        return f"`{json.dumps(prop['const'])}`"
    if "enum" in prop:
        return " \\| ".join(f"`{json.dumps(v)}`" for v in prop["enum"])
    if "anyOf" in prop:
        parts = [_type(p) for p in prop["anyOf"] if p.get("type") != "null"]
        return " \\| ".join(parts)
    t = prop.get("type", "any")
    if t == "array":
        items = prop.get("items", {})
        n = prop.get("minItems")
        size = f"{n} " if n is not None and n == prop.get("maxItems") else ""
        inner = "tables" if "$ref" in items else _type(items) if items else "any"
        return f"list of {size}{inner}"
    return {"number": "float", "integer": "int", "string": "string", "boolean": "bool"}.get(t, str(t))


def _range(prop: dict[str, Any]) -> str:
    for p in [prop, *prop.get("anyOf", [])]:
        lo = [f"> {p['exclusiveMinimum']:g}"] if "exclusiveMinimum" in p else []
        lo += [f">= {p['minimum']:g}"] if "minimum" in p else []
        hi = [f"< {p['exclusiveMaximum']:g}"] if "exclusiveMaximum" in p else []
        hi += [f"<= {p['maximum']:g}"] if "maximum" in p else []
        if lo or hi:
            return ", ".join(lo + hi)
    return ""


def _default(key: str, prop: dict[str, Any], required: list[str]) -> str:
    if key in required:
        return "required"
    if "default" not in prop:
        return ""
    d = prop["default"]
    if d is None:
        return "unset"
    if isinstance(d, dict):
        return "see below"
    return f"`{json.dumps(d)}`"


def _table(sub: dict[str, Any]) -> list[str]:
    rows = ["| key | type | default | range | description |", "|---|---|---|---|---|"]
    required = sub.get("required", [])
    for key, prop in sub.get("properties", {}).items():
        desc = _clean(str(prop.get("description", "")))
        rows.append(f"| `{key}` | {_type(prop)} | {_default(key, prop, required)} | {_range(prop)} | {desc} |")
    return rows


def _clean(text: str) -> str:
    """One line, Sphinx roles and double backquotes reduced to Markdown code."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", " ".join(text.split()))
    return text.replace("``", "`").replace("|", "\\|")


def _intro(sub: dict[str, Any]) -> list[str]:
    text = _clean(str(sub.get("description", "")).split("\n\n")[0])
    return [text, ""] if text else []


def schema_markdown(schema: dict[str, Any] | None = None) -> str:
    """A Markdown reference of every table and key of a scenario file: one table per
    section (type, default, allowed range, description), one per path type."""
    schema = scenario_json_schema() if schema is None else schema
    defs = schema.get("$defs", {})
    lines = ["### Top level", "", *_table(schema), ""]
    for key, prop in schema["properties"].items():
        ref = prop.get("$ref") or next((a["$ref"] for a in prop.get("anyOf", []) if "$ref" in a), None)  # optional tables
        if ref is not None:
            name = _ref_name(ref)
            lines += [f"### `[{key}]`", "", *_intro(defs[name]), *_table(defs[name]), ""]
        elif "oneOf" in prop:
            lines += [f"### `[{key}]`", "", f"One table per `{prop['discriminator']['propertyName']}`:", ""]
            for ref in prop["oneOf"]:
                sub = defs[_ref_name(ref["$ref"])]
                tag = sub["properties"][prop["discriminator"]["propertyName"]].get("const")
                lines += [f"#### `[{key}]` with `type = {json.dumps(tag)}`", "", *_intro(sub), *_table(sub), ""]
                for k2, p2 in sub["properties"].items():
                    if "$ref" in p2.get("items", {}):
                        item = defs[_ref_name(p2["items"]["$ref"])]
                        lines += [f"#### Entries of `[{key}].{k2}`", "", *_intro(item), *_table(item), ""]
        elif "$ref" in prop.get("items", {}):
            name = _ref_name(prop["items"]["$ref"])
            lines += [f"### `[[{key}]]` (repeatable)", "", *_intro(defs[name]), *_table(defs[name]), ""]
        elif "oneOf" in prop.get("items", {}):  # a repeatable table, one model per type ([[obstacles]])
            items = prop["items"]
            tag_key = items["discriminator"]["propertyName"]
            lines += [f"### `[[{key}]]` (repeatable)", "", f"One table per `{tag_key}`:", ""]
            for ref in items["oneOf"]:
                sub = defs[_ref_name(ref["$ref"])]
                tag = sub["properties"][tag_key].get("const")
                lines += [f"#### `[[{key}]]` with `type = {json.dumps(tag)}`", "", *_intro(sub), *_table(sub), ""]
    return "\n".join(lines).rstrip() + "\n"
