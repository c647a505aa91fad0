"""Sphinx configuration of the ftcontrol documentation.

Build: ``pip install -e '.[docs]' && sphinx-build -W --keep-going -b html docs docs/_build/html``.
The scenario reference (``_generated/scenario_schema.md``) is written here at build time
from :func:`ftcontrol.sim.schema_doc.schema_markdown`, so it always matches the schema.
"""

from __future__ import annotations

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

generated = Path(__file__).parent / "_generated"
generated.mkdir(exist_ok=True)
_text = "# Scenario files: reference\n\n" + (
    "Every table and key of a scenario TOML file, generated from the pydantic schema "
    "(`ftcontrol.sim.scenario`) when these pages are built; `ftcontrol schema --markdown` prints the same.\n\n"
) + schema_markdown()
_target = generated / "scenario_schema.md"
if not _target.exists() or _target.read_text() != _text:
    _target.write_text(_text)
