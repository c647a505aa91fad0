"""The layout holds: imports flow one way through the layers, no module imports another's
private names or forms an import circle, functions stay small, only the CLI knows argparse,
and no library module changes global state (matplotlib's backend, the caller's environment).
Modules have no line cap: they are split along concepts (issue 21)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import PKG


LAYERS: dict[str, int] = {
    "startup": 0,
    "errors": 0,
    "validation": 0,
    "resources": 0,
    "memo": 0,
    "_lazy": 0,
    "core": 1,
    "control": 2,
    "sim": 3,
    "planning": 3,  # the oracle and the planner: beside the simulation (which plans before it runs)
    "io": 4,
    "experiments": 5,
    "cli": 6,
    "__main__": 6,
    "__init__": 7,  # the public API re-exports from every layer
}
MAX_FUNCTION_LINES = 60  # body lines, docstring excluded

MODULES = sorted(p for p in PKG.rglob("*.py"))


def _layer(path: Path) -> str:
    rel = path.relative_to(PKG)
    return rel.parts[0].removesuffix(".py") if len(rel.parts) == 1 else rel.parts[0]


def _ftcontrol_imports(tree: ast.AST) -> list[tuple[int, str]]:
    """Every ``ftcontrol.<layer>`` imported anywhere in the module (function-level too)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("ftcontrol"):
            parts = node.module.split(".")
            if len(parts) > 1:
                out.append((node.lineno, parts[1]))
            else:  # from ftcontrol import x
                out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append((node.lineno, "<relative>"))
        elif isinstance(node, ast.Import):
            out.extend((node.lineno, a.name.split(".")[1]) for a in node.names if a.name.startswith("ftcontrol."))
    return out


def test_every_module_belongs_to_a_layer() -> None:
    assert {_layer(p) for p in MODULES} <= set(LAYERS), {_layer(p) for p in MODULES} - set(LAYERS)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_flow_one_way(path: Path) -> None:
    own = _layer(path)
    for line, target in _ftcontrol_imports(ast.parse(path.read_text())):
        assert target != "<relative>", f"{path.name}:{line}: use absolute ftcontrol.* imports"
        if own == "__init__" or target == "__version__":
            continue
        assert target in LAYERS, f"{path}:{line}: unknown layer {target!r}"
        assert LAYERS[target] <= LAYERS[own], f"{path.relative_to(PKG)}:{line} ({own}) imports ftcontrol.{target}, a later layer"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_function_sizes(path: Path) -> None:
    src = path.read_text()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            first = body[0]
            doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str)
            start = (body[1].lineno if len(body) > 1 else first.end_lineno) if doc else first.lineno
            length = (node.end_lineno or start) - (start or 0) + 1
            assert length <= MAX_FUNCTION_LINES, f"{path.relative_to(PKG)}:{node.lineno} {node.name}: {length} lines"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_library_code_is_a_library(path: Path) -> None:
    """Only the CLI imports argparse; nothing switches matplotlib's backend, uses pyplot's
    global figures, or writes the caller's environment."""
    src = path.read_text()
    tree = ast.parse(src)
    rel = path.relative_to(PKG)
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    if _layer(path) not in ("cli", "__main__"):
        assert "argparse" not in names, f"{rel} imports argparse"
    assert "matplotlib.pyplot" not in names, f"{rel} uses pyplot (build a matplotlib.figure.Figure)"
    assert "matplotlib.use(" not in src, f"{rel} switches matplotlib's backend"
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Subscript) and ast.unparse(t.value) == "os.environ":
                    pytest.fail(f"{rel}:{node.lineno} writes os.environ")
        if isinstance(node, ast.Call) and ast.unparse(node.func) in ("os.environ.setdefault", "os.environ.update", "os.putenv"):
            pytest.fail(f"{rel}:{node.lineno} writes os.environ")


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_no_private_names_of_another_module(path: Path) -> None:
    """No ``from ftcontrol.x import _name`` (a module's private names are its own)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ftcontrol"):
            private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
            assert not private, f"{path.relative_to(PKG)}:{node.lineno} imports {private} from {node.module}"


NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make"}
"""Public methods of namedtuples despite the underscore."""
OTHER_LIBRARIES = {"os._exit", "results._writer"}
"""Underscored names of other libraries: ``os._exit`` is public; ``results._writer`` is the
writing end of a multiprocessing pool's result pipe, which ``ftcontrol.experiments.workers``
closes once every worker is gone so that a worker stopped half-way through a result cannot
leave the pool's manager thread (and the interpreter at exit) waiting for ever: CPython has
no public call for it (the pool's other internals are read there the same way)."""


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_no_private_attributes_of_another_modules_objects(path: Path) -> None:
    """``obj._attr`` only on ``self``/``cls`` or for a private name the module itself defines
    (its own classes' attributes): no module reads another's private attributes."""
    tree = ast.parse(path.read_text())
    own: set[str] = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            own.add(n.name)
        elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
            own.add(n.attr)
        elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            own.add(n.target.id)
        elif isinstance(n, ast.Assign):
            own.update(t.id for t in n.targets if isinstance(t, ast.Name))
    for n in ast.walk(tree):
        if not (isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")):
            continue
        if (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls")) or n.attr in own | NAMEDTUPLE_API:
            continue
        assert ast.unparse(n) in OTHER_LIBRARIES, f"{path.relative_to(PKG)}:{n.lineno} reads {ast.unparse(n)}"


def test_no_import_circle_between_modules() -> None:
    """The graph of module-level imports between ftcontrol modules has no cycle (imports inside
    functions and ``TYPE_CHECKING`` blocks included: a circle through them is still one)."""
    names = {_module_name(p): p for p in MODULES}
    graph: dict[str, set[str]] = {}
    for name, path in names.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("ftcontrol"):
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    deps.add(sub if sub in names else node.module)
        graph[name] = {d for d in deps if d in names and d != name and not names[d].name == "__init__.py"}
    state: dict[str, int] = {}

    def visit(n: str, trail: list[str]) -> None:
        state[n] = 1
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*trail[trail.index(d):], d]) if d in trail else d)
            if d not in state:
                visit(d, [*trail, d])
        state[n] = 2

    for n in sorted(graph):
        if n not in state and not names[n].name == "__init__.py":
            visit(n, [n])


def test_public_api() -> None:
    """What a mink user expects at the top level, each documented."""
    import ftcontrol

    for name in (
        "ArmKinematics", "load_model", "fault_tolerance", "fault_tolerance_gradient", "relative_manipulability",
        "reduced_manipulability", "ControllerConfig", "FaultTolerantController", "STRATEGIES", "get_strategy",
        "register_strategy", "load_scenario", "run_scenario",
    ):
        obj = getattr(ftcontrol, name)
        assert name in ftcontrol.__all__
        if callable(obj):
            assert (obj.__doc__ or "").strip(), f"{name} has no docstring"


RERUN_LINES = 900
"""The most lines the modules importing the Rerun SDK may hold together."""


def _imports_rerun(tree: ast.AST) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "rerun" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "rerun":
            return True
    return False


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_rerun_through_its_public_api_only(path: Path) -> None:
    """No module imports ``rerun_bindings`` (Rerun's native module) or a private name of the
    Rerun SDK (``from rerun.x import _y``, ``rr._y``, ``RecordingStream._from_native``)."""
    tree = ast.parse(path.read_text())
    rel = path.relative_to(PKG)
    aliases = {"rerun"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                assert a.name.split(".")[0] != "rerun_bindings", f"{rel}:{node.lineno} imports rerun_bindings"
                if a.name.split(".")[0] == "rerun":
                    aliases.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            assert mod.split(".")[0] != "rerun_bindings", f"{rel}:{node.lineno} imports rerun_bindings"
            if mod.split(".")[0] == "rerun":
                assert not any(p.startswith("_") for p in mod.split(".")), f"{rel}:{node.lineno} imports {mod}"
                for a in node.names:
                    assert not a.name.startswith("_"), f"{rel}:{node.lineno} imports {mod}.{a.name}"
                    aliases.add(a.asname or a.name)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            assert not (isinstance(root, ast.Name) and root.id in aliases), f"{rel}:{node.lineno} uses {ast.unparse(node)}"
            assert node.attr != "_from_native", f"{rel}:{node.lineno} uses {ast.unparse(node)}"


def test_the_recording_is_small_and_in_process() -> None:
    """The modules importing Rerun hold at most RERUN_LINES lines together; nothing starts a
    recording helper process or maps shared memory (only the live viewer is a process:
    ``ftcontrol/io/rerun_live.py``)."""
    rerun_modules = {p: len(p.read_text().splitlines()) for p in MODULES if _imports_rerun(ast.parse(p.read_text()))}
    assert rerun_modules and sum(rerun_modules.values()) <= RERUN_LINES, rerun_modules
    for path in (p for p in MODULES if p.parent.name == "io"):
        src = path.read_text()
        for word in ("memfd_create", "shared_memory", "mmap", "multiprocessing"):
            assert word not in src, f"{path.relative_to(PKG)} uses {word}"
        if path.name != "rerun_live.py":
            assert "subprocess" not in src, f"{path.relative_to(PKG)} starts a process"
