"""Output file names live in one module (ftcontrol.io.filenames): every other module uses its
constants, and a name defined there is one --force may clear."""

from __future__ import annotations

import ast
from pathlib import Path

from ftcontrol.io import filenames
from ftcontrol.io.outdir import OUTPUT_NAMES, RUN_NAMES

PACKAGE = Path(__file__).resolve().parents[2] / "ftcontrol"


def test_every_name_constant_is_an_output_name() -> None:
    consts = {v for k, v in vars(filenames).items() if k.isupper() and isinstance(v, str)}
    assert consts == set(filenames.OUTPUT_NAMES) and OUTPUT_NAMES is filenames.OUTPUT_NAMES
    assert RUN_NAMES <= OUTPUT_NAMES and {"summary.json", "run.rrd"} <= RUN_NAMES
    assert filenames.HEATMAP_PATTERN.fullmatch(filenames.heatmap_name("relative-maximin/free"))


def test_no_module_spells_an_output_name() -> None:
    """No string literal in the package (docstrings aside) is an output file name, except
    in ftcontrol/io/filenames.py."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "filenames.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                if node.value in OUTPUT_NAMES or filenames.HEATMAP_PATTERN.fullmatch(node.value):
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {node.value!r}")
    assert found == []
