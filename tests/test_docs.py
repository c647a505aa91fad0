"""The documentation cannot drift: every snippet of README.md and docs/*.md runs, and every
link, command and option it mentions exists.

The conventions (stated in docs/index.md too), for each page, its fenced blocks in order:

* a ```python block is executed; the blocks of one page share one namespace;
* in a ```console block every ``$ ftcontrol ...`` line, in a ```bash (or ```sh) block every
  line starting with ``ftcontrol ``, is run as the ``ftcontrol`` command (continuation lines
  ending in a backslash joined) and must exit with 0; a ``rerun FILE.rrd`` line (the viewer)
  is not run, but the recordings it names must exist by then;
* a ```toml block whose first line is ``# file: NAME`` is written to ``NAME`` first;
* a block whose first line is ``# doc-test: skip (<reason>)`` is not run (say why: a command
  that takes more than ~20 s, an interactive viewer, ...); ``# doc-test: exit N`` makes N the
  exit status the block's commands must return.

Everything runs in a temporary copy of the repository root: a folder whose entries are links
to the repository's (``models``, ``scenarios``, ``examples``, ...) beside a link ``../shared``
to the repository's neighbour, so a snippet reads what it would read from the root of a
checkout and everything it writes (``runs/``, ``my_circle.toml``, a temporary folder) lands
in the test's own folder; an ``--out`` or ``-o`` that would land in the repository itself is
redirected there too.
"""

from __future__ import annotations

import argparse
import os
import re
import runpy
import shlex
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from conftest import ROOT
from ftcontrol import cli
from ftcontrol.core.urdf import package_dirs

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
IDS = [str(p.relative_to(ROOT)) for p in PAGES]
RUN_LANGS = {"bash", "sh", "console"}
SKIP = re.compile(r"^# doc-test: skip \((.+)\)\s*$")
EXIT = re.compile(r"^# doc-test: exit (\d+)\s*$")
FILE = re.compile(r"^# file: (\S+)\s*$")
OUT_OPTIONS = ("--out", "-o", "--output")


@dataclass(frozen=True)
class Block:
    """A fenced code block: its info string's first word, its text and its first line number."""

    lang: str
    text: str
    line: int

    @property
    def first(self) -> str:
        return self.text.split("\n", 1)[0].strip()


def blocks(text: str) -> list[Block]:
    """The fenced (```) blocks of a Markdown page, in order."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"^(\s*)(`{3,})(.*)$", lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start, body = m[2], (m[3].strip().split() or [""])[0], i + 1, []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(m[1]):] if lines[i].startswith(m[1]) else lines[i])
            i += 1
        out.append(Block(lang, "\n".join(body) + "\n", start))
        i += 1
    return out


def prose(text: str) -> str:
    """The page without its fenced blocks (their lines kept empty, so line numbers stay)."""
    lines = text.splitlines()
    for b in blocks(text):
        for k in range(b.line - 1, b.line + b.text.count("\n") + 1):
            if k < len(lines):
                lines[k] = ""
    return "\n".join(lines)


def commands(block: Block) -> list[str]:
    """The ``ftcontrol`` (and ``rerun``) command lines of a console or bash block."""
    joined, cur = [], ""
    for raw in block.text.splitlines():
        line = raw.rstrip()
        cur = f"{cur} {line.strip()}" if cur else line
        if cur.endswith("\\"):
            cur = cur[:-1].rstrip()
            continue
        joined.append(cur)
        cur = ""
    joined.append(cur)
    out = []
    for line in joined:
        if block.lang == "console":
            if not line.startswith("$ "):
                continue  # output shown under a command
            line = line[2:].strip()
        if line.startswith(("ftcontrol ", "rerun ")):
            out.append(line)
    return out


# --- the command line as the parser knows it ------------------------------------------------


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    return {name: sp for a in p._actions if isinstance(a, argparse._SubParsersAction) for name, sp in a.choices.items()}


def _options(p: argparse.ArgumentParser) -> set[str]:
    return {opt for a in p._actions for opt in a.option_strings}


def check_command(words: list[str], where: str) -> list[str]:
    """Problems with one mention of a command: ``words`` starts after ``ftcontrol``; only the
    subcommand (and nested subcommand) and the long options are checked, placeholders and
    values are not."""
    parser = cli.build_parser()
    subs = _subparsers(parser)
    if not words or words[0].startswith("-"):
        return [f"{where}: `ftcontrol {' '.join(words)}`: {opt} is not an option of ftcontrol"
                for opt in re.findall(r"(?<![\w-])--[a-z][\w-]*", " ".join(words)) if opt not in _options(parser)]
    if words[0] not in subs:
        return [f"{where}: `ftcontrol {words[0]}` is not a command (commands: {', '.join(subs)})"]
    p, rest, name = subs[words[0]], words[1:], words[0]
    nested = _subparsers(p)
    if nested:
        if rest and not rest[0].startswith("-") and rest[0] not in nested:
            return [f"{where}: `ftcontrol {name} {rest[0]}` is not a command (commands: {', '.join(nested)})"]
        if rest and rest[0] in nested:
            p, name, rest = nested[rest[0]], f"{name} {rest[0]}", rest[1:]
    opts = _options(p)
    text = " ".join(rest)
    return [f"{where}: `ftcontrol {name}` has no option {opt}" for opt in re.findall(r"(?<![\w-])--[a-z][\w-]*", text)
            if opt not in opts]


def mentions(page: Path) -> list[tuple[str, str]]:
    """``(text, where)`` of every command-like piece of code on a page: each line of its code
    blocks (not Python) and each inline code span of its prose."""
    text = page.read_text(encoding="utf-8")
    out = []
    for b in blocks(text):
        if b.lang in ("python", "toml", "json") or b.lang.startswith("{"):
            continue
        for k, line in enumerate(b.text.splitlines()):
            line = line.strip()
            out.append((line[2:] if line.startswith("$ ") else line, f"{page.name}:{b.line + 1 + k}"))
    body = prose(text)
    for m in re.finditer(r"(?<!`)`([^`]+)`(?!`)", body):  # a span may wrap onto the next line
        out.append((" ".join(m[1].split()), f"{page.name}:{body.count(chr(10), 0, m.start()) + 1}"))
    return out


# --- running a page --------------------------------------------------------------------------


@pytest.fixture
def checkout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder that reads like the repository root and writes into ``tmp_path``."""
    root = tmp_path / "repo"
    root.mkdir()
    for entry in ROOT.iterdir():
        if entry.name not in {".git", ".venv", "runs", "figures"}:
            (root / entry.name).symlink_to(entry)
    if (ROOT.parent / "shared").exists():
        (tmp_path / "shared").symlink_to(ROOT.parent / "shared")
    (tmp_path / "tmp").mkdir()
    monkeypatch.chdir(root)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    return root


def _redirect_outputs(words: list[str], root: Path, out_root: Path) -> list[str]:
    """``words`` with every output path that would land inside the repository itself (through
    a link of the copy) or outside the test's folder sent to ``out_root`` instead."""
    words = list(words)
    for k, w in enumerate(words[:-1]):
        if w in OUT_OPTIONS:
            target = Path(os.path.realpath(root / words[k + 1]))
            if target.is_relative_to(ROOT.resolve()) or not target.is_relative_to(root.parent.resolve()):
                words[k + 1] = str(out_root / f"{k}-{Path(words[k + 1]).name or 'out'}")
    return words


def run_command(line: str, expect: int, where: str, root: Path, capsys: pytest.CaptureFixture[str]) -> None:
    words = shlex.split(line, comments=True)
    assert not {"|", "||", "&&", ";", ">", ">>", "<"} & set(words), f"{where}: not a plain command: {line}"
    if words[0] == "rerun":  # no viewer here: the recordings it would open exist
        missing = [w for w in words[1:] if w.endswith(".rrd") and not (root / w).is_file()]
        assert not missing, f"{where}: `{line}`: no such recording {missing}"
        return
    args = _redirect_outputs(words[1:], root, root.parent / "out")
    try:
        code = cli.main(args)
    except SystemExit as exc:  # --help, argparse usage errors
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    assert code == expect, f"{where}: `{line}` exited {code}, expected {expect}:\n{cap.err[-3000:]}"


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_page_snippets_run(page: Path, checkout: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Every Python block, command and named TOML file of the page, in order."""
    text = page.read_text(encoding="utf-8")
    if "package://example-robot-data" in text and not any((d / "robots").is_dir() for d in package_dirs("example-robot-data")):
        pytest.skip("example-robot-data is not installed (pip install 'ftcontrol[arms]')")
    namespace: dict[str, object] = {"__name__": "__doc_test__"}
    for b in blocks(text):
        where = f"{page.relative_to(ROOT)}:{b.line}"
        skip = SKIP.match(b.first)
        if skip:
            assert skip[1].strip(), f"{where}: a skipped block says why"
            continue
        if b.lang == "toml" and FILE.match(b.first):
            target = checkout / FILE.match(b.first)[1]  # type: ignore[index]
            assert not target.exists() or not target.resolve().is_relative_to(ROOT.resolve()), where
            target.write_text(b.text, encoding="utf-8")
        elif b.lang == "python":
            exec(compile(b.text, where, "exec"), namespace)  # the page's own code
        elif b.lang in RUN_LANGS:
            m = EXIT.match(b.first)
            for line in commands(b):
                run_command(line, int(m[1]) if m else 0, where, checkout, capsys)
    capsys.readouterr()


# --- links, commands and options -------------------------------------------------------------


def _slug(heading: str) -> str:
    """The anchor of a Markdown heading (GitHub's and MyST's rule)."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    return {_slug(m[1]) for m in re.finditer(r"^#{1,6} (.+)$", prose(page.read_text(encoding="utf-8")), re.M)}


def _generated_pages() -> set[str]:
    """The pages docs/conf.py writes into docs/_generated when the documentation is built."""
    return set(re.findall(r'_write\("([\w.]+)"', (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")))


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_relative_links_exist(page: Path) -> None:
    """Every relative link and image of the page points to a file of the repository (or a
    page the documentation build generates), and every #anchor to a heading of it."""
    problems = []
    text = re.sub(r"`[^`\n]*`", "", prose(page.read_text(encoding="utf-8")))
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^[a-z][a-z+]*:", target):
            continue  # https:, mailto:
        path, _, anchor = target.partition("#")
        dest = page if not path else (page.parent / path)
        rel = os.path.relpath(dest, ROOT)
        if rel.startswith("docs/_generated/"):
            if dest.name not in _generated_pages():
                problems.append(f"{page.name}: {target}: docs/conf.py does not generate {dest.name}")
            continue
        if not dest.exists():
            problems.append(f"{page.name}: {target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            problems.append(f"{page.name}: {target}: no heading with that anchor in {rel}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_commands_and_options_exist(page: Path) -> None:
    """Every ``ftcontrol`` command and option the page mentions in code exists in the
    parser (what ``--help`` prints); a bare option (`` `--force` ``) must be an option of some
    ftcontrol command or of another command shown on the page (a benchmark's, pip's)."""
    parser = cli.build_parser()
    every = _options(parser)
    for sp in _subparsers(parser).values():
        every |= _options(sp) | {o for n in _subparsers(sp).values() for o in _options(n)}
    problems, others, bare = [], set(), []
    for text, where in mentions(page):
        m = re.search(r"(?:^|[\s(])ftcontrol ((?:[a-z-]+|--?[a-z][\w-]*)(?: .*)?)$", text)
        if m and not text.startswith(("python", "pip", "import", "from")):
            words = m[1].split()
            if words[0].startswith("-") or words[0].islower():
                problems += check_command(words, where)
        elif re.match(r"^--[a-z][\w-]*(?:[ =].*)?$", text):
            bare.append((re.match(r"^--[a-z][\w-]*", text)[0], where))  # type: ignore[index]
        else:
            others |= set(re.findall(r"(?<![\w-])--[a-z][\w-]*", text))
    for script in set(re.findall(r"benchmarks/\w+\.py", page.read_text(encoding="utf-8"))):
        if (ROOT / script).is_file():  # a benchmark the page runs: its own options
            others |= set(re.findall(r"""add_argument\(\s*["'](--[\w-]+)""", (ROOT / script).read_text(encoding="utf-8")))
    problems += [f"{where}: {opt} is no option of ftcontrol nor of a command on this page"
                 for opt, where in bare if opt not in every | others]
    assert not problems, "\n".join(problems)


CITED_PATH = re.compile(r"(?<![\w/.~-])((?:ftcontrol|tests|benchmarks|examples|scenarios|models|docs)/[\w/.-]*\w\.(?:py|md|toml|xml|csv|png))\b")
CITED_NAME = re.compile(r"(?<![\w/.~<>{}-])([\w-]+\.(?:py|md))\b")
WRITTEN_NAMES = {"summary.md", "report.md"}  # files ftcontrol writes into an output folder


def test_cited_files_exist() -> None:
    """Every repository file the pages and the package's docstrings and comments name exists:
    a path (``tests/io/test_recording_io.py``, ``docs/measures.md``) at the repository root
    (or among the pages docs/conf.py generates), a bare ``name.py`` / ``name.md`` somewhere in
    the repository."""
    names = set(WRITTEN_NAMES)
    for _folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if not d.startswith(".") and d not in {"runs", "_build", "__pycache__"}]
        names |= set(files)
    problems = []
    for f in [*PAGES, *sorted((ROOT / "ftcontrol").rglob("*.py"))]:
        text = f.read_text(encoding="utf-8")
        for m in CITED_PATH.finditer(text):
            generated = m[1].startswith("docs/_generated/") and Path(m[1]).name in _generated_pages()
            if not (ROOT / m[1]).exists() and not generated:
                problems.append(f"{f.relative_to(ROOT)}: {m[1]}: no such file")
        problems += [f"{f.relative_to(ROOT)}: {m[1]}: no file of that name in the repository"
                     for m in CITED_NAME.finditer(text) if m[1] not in names]
    assert not problems, "\n".join(problems)


# --- the front page and the generated pages --------------------------------------------------


QUICK_START = (
    "python3.11 -m venv .venv && . .venv/bin/activate && pip install -e . && ftcontrol run\n"
    "python3.11 -m venv .venv && . .venv/bin/activate && pip install -q -e '.[test]' && python -m pytest -q\n"
)


def test_readme_is_a_front_page() -> None:
    """At most 250 lines, opening with the two quick-start lines; CI runs the second."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    first = blocks(text)[0]
    assert (first.lang, first.text) == ("bash", QUICK_START)
    assert QUICK_START.splitlines()[1] in (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "scenario-schema:start" not in text  # the scenario reference lives in docs/ alone


def test_generated_pages_match_the_code(tmp_path: Path) -> None:
    """docs/conf.py writes the scenario reference, the strategy table, the shipped scenarios
    and the command reference from the code (run here on a copy, so nothing is written into
    docs/)."""
    from ftcontrol.control.strategies.registry import strategy_names
    from ftcontrol.sim.schema_doc import schema_markdown

    (tmp_path / "docs").mkdir()
    shutil.copy(ROOT / "docs" / "conf.py", tmp_path / "docs" / "conf.py")
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    path, columns = list(sys.path), os.environ.get("COLUMNS")
    try:
        runpy.run_path(str(tmp_path / "docs" / "conf.py"))
    finally:
        sys.path[:] = path  # conf.py puts its repository first
    assert os.environ.get("COLUMNS") == columns
    out = tmp_path / "docs" / "_generated"
    assert sorted(p.name for p in out.iterdir()) == sorted(_generated_pages())
    assert (out / "scenario_schema.md").read_text().endswith(schema_markdown())
    table = (out / "strategies.md").read_text()
    assert [row.split("`")[1] for row in table.splitlines()[2:]] == list(strategy_names())
    assert "r_i + dt grad r_i . qdot >= t" in table  # relative-maximin linearises r_i, not r_i^2
    shipped = (out / "shipped_scenarios.md").read_text()
    assert [row.split("`")[1] for row in shipped.splitlines()[2:]] == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    help_text = (out / "cli.md").read_text()
    for name, sp in _subparsers(cli.build_parser()).items():
        for nested in _subparsers(sp) or {"": sp}:
            assert f"## `ftcontrol {name}{' ' + nested if nested else ''}`" in help_text
    for opt in ("--resume", "--detection-delay", "--markdown", "--modified"):
        assert opt in help_text


def test_the_checks_catch_drift() -> None:
    """The checkers themselves: a missing command, option, file and anchor are found."""
    assert check_command(["bogus"], "x") and check_command(["run", "--bogus"], "x")
    assert check_command(["model", "from-bogus"], "x") and check_command(["model", "from-dh", "--bogus"], "x")
    assert not check_command(["campaign", "s.toml", "--resume", "--tasks", "4"], "x")
    assert not check_command(["model", "from-dh", "t.csv", "-o", "o.xml", "--modified"], "x")
    b = blocks("a\n```console\n$ ftcontrol run x \\\n   --no-log\nout line\n$ rerun x.rrd\n```\n")
    assert commands(b[0]) == ["ftcontrol run x --no-log", "rerun x.rrd"]
    assert _slug("## `ftcontrol run`"[3:]) == "ftcontrol-run" and _slug("Errors, exit statuses") == "errors-exit-statuses"
