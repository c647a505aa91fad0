"""Sphinx configuration of the ftcontrol documentation.

Build: ``pip install -e '.[docs]' && sphinx-build -W --keep-going -b html docs docs/_build/html``.
Four pages are written here at build time from the code, so they always match it:
``_generated/scenario_schema.md`` (the scenario reference, from
:func:`ftcontrol.sim.schema_doc.schema_markdown`), ``_generated/strategies.md`` (every
registered strategy, from :mod:`ftcontrol.control.strategies.registry`),
``_generated/shipped_scenarios.md`` (the files in ``scenarios/``) and ``_generated/cli.md``
(every command's ``--help``, from :func:`ftcontrol.cli.build_parser`).
"""

from __future__ import annotations

import inspect
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftcontrol import __version__  # noqa: E402
from ftcontrol.sim.schema_doc import schema_markdown  # noqa: E402

project = "ftcontrol"
author = "ftcontrol developers"
release = version = __version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax", "sphinx.ext.viewcode", "myst_parser"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
exclude_patterns = ["_build"]
templates_path: list[str] = []

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes:" as fields: no duplicate of the NamedTuple fields autodoc lists
suppress_warnings = ["myst.header"]

html_theme = "alabaster"
html_title = f"ftcontrol {version}"


def strategies_markdown() -> str:
    """A Markdown table of every registered strategy: name, the degree of redundancy
    ``n - m`` it needs, and its objective (the first paragraph of its class docstring, or
    the summary a factory was registered with)."""
    from ftcontrol.control.strategies.registry import get_strategy, strategy_names

    rows = ["| name | needs `n - m` | secondary objective |", "|---|---|---|"]
    for name in strategy_names():
        info = get_strategy(name)
        doc = inspect.getdoc(info.cls) if info.cls is not None else None
        text = " ".join(doc.split("\n\n", 1)[0].split()) if doc else info.summary
        text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text).replace("``", "`").replace("|", "\\|")
        rows.append(f"| `{name}` | {info.min_redundancy} | {text} |")
    return "\n".join(rows) + "\n"


def cli_markdown() -> str:
    """Every ``ftcontrol`` command's ``--help`` (formatted for 100 columns), in the order of
    the parser, nested commands (``model from-dh``, ...) included."""
    import argparse

    from ftcontrol.cli import build_parser

    def subparsers(p: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
        acts = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        return [sp for a in acts for sp in dict.fromkeys(a.choices.values())]

    out = []
    todo = [build_parser()]
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal width it finds here
    try:
        while todo:
            p = todo.pop(0)
            children = subparsers(p)
            if p.prog != "ftcontrol" and not children:
                out += [f"## `{p.prog}`", "", "```text", p.format_help().rstrip(), "```", ""]
            todo[:0] = children
    finally:
        if columns is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = columns
    return "\n".join(out)


def shipped_scenarios_markdown() -> str:
    """A Markdown table of the shipped scenarios (``scenarios/*.toml``): arm, task, path,
    strategy and failures as each file sets them, and its ``description``."""
    import tomllib

    rows = ["| scenario | arm, task | path | strategy | failures | description |", "|---|---|---|---|---|---|"]
    for f in sorted((ROOT / "scenarios").glob("*.toml")):
        d = tomllib.loads(f.read_text(encoding="utf-8"))
        model, path = d.get("model", {}), d.get("path", {})
        arm = Path(str(model.get("path", "?"))).stem
        arm = Path(str(model["path"])).parent.name if arm == "scene" else arm
        task = model.get("task", "pose")
        task = ",".join(map(str, task)) if isinstance(task, list) else task
        fails = ", ".join(f"`{x['joint']}` at {x['time']:g} s" + (" (free)" if x.get("mode") == "free" else "")
                          for x in d.get("failures", [])) or ("none (the campaign injects them)"
                                                             if f.stem.startswith("campaign") else "none")
        strategy = d.get("controller", {}).get("strategy", "relative-maximin")
        duration = f", {path['duration']:g} s" if "duration" in path else ""
        rows.append(f"| `{f.stem}` | {arm}, {task} | {path.get('type', '?')}{duration} | `{strategy}` | {fails} | "
                    f"{d.get('description', '')} |")
    return "\n".join(rows) + "\n"


def _write(name: str, text: str) -> None:
    target = Path(__file__).parent / "_generated" / name
    target.parent.mkdir(exist_ok=True)
    if not target.exists() or target.read_text() != text:
        target.write_text(text)


_write("scenario_schema.md", "# Scenario files: reference\n\n" + (
    "Every table and key of a scenario TOML file, generated from the pydantic schema "
    "(`ftcontrol.sim.scenario`) when these pages are built; `ftcontrol schema --markdown` prints the same.\n\n"
) + schema_markdown())
_write("strategies.md", strategies_markdown())
_write("shipped_scenarios.md", shipped_scenarios_markdown())
_write("cli.md", cli_markdown())
