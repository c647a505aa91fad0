"""Adversarial pass over output folders, campaign stores and signals (issue 20), as a hostile
user would try them on the real command line.

Run: ``PYTHONPATH=. python benchmarks/attacks_outdir.py [--seed S] [--jobs J] [--only CATEGORY]``.

Three categories, each a list of generated attacks (seeded, so a run is reproducible):

* ``output-folder security``: ``--force`` on folders ftcontrol did not write (a home-like
  folder, with a planted marker, ``--out .``, a link to it, a folder named ``summary.json``,
  a user's file in a per-strategy folder, ...) through every writing command; links planted
  at every name ftcontrol opens in a folder, then resumed or forced; ``runs/<name>/latest`` as
  a file; ``--out ""``. Held: exit 2 with one ``ftcontrol: error:`` line, no traceback, and
  every file of the attack's folder byte for byte as before (and no ``.lock`` made).
* ``campaign damage and concurrency``: every kind of ``results.csv`` damage and foreign rows
  (another scenario's rows, with their valid checksums, whole or mixed in) resumed, each to
  exactly the rows of an undamaged campaign (timing columns aside); edited manifests
  refused; every command on a folder another process has locked; two commands started
  together on one folder (exactly one exits 0, the other 2 with one line, the folder holds
  the winner's whole results). Held as stated.
* ``signals``: SIGINT, SIGTERM and SIGHUP sent by the process to itself at the start of
  given imports of the start-up (its package, numpy, the solvers, MuJoCo's native
  initialisation, ...), at seeded random moments from its first line of code (only signals
  sent once ``/proc/<pid>/status`` shows ftcontrol's handlers are counted: before that the
  interpreter itself is starting, and how long that takes is printed), at random moments of
  a run, of a comparison (one and two workers) and of a campaign (then resumed to the rows
  of an undamaged one), during the final writes, twice in a row, and a worker stopped while
  sending its result. Held: the exit status 128 + signal, one line ``ftcontrol:
  interrupted ...`` (what it says agrees with ``summary.json``), no traceback, no
  ImportError, an exit within 30 s (a hang is a break), readable files.

Prints one line per category (tried / held / broke) and one line per break.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from harness import pool_stop_script, signal_hook_script, write_planar3r_scenario  # noqa: E402  (tests/harness.py)

STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
SIGS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
CAMPAIGN = ["--strategies", "min-norm", "--times", "1"]
TIMING = ("wall_time", "realtime_factor")


@dataclass
class Attack:
    category: str
    name: str
    run: Callable[[Path], str | None]  # None: held; else why it broke
    subprocess: bool = False


# ---------------------------------------------------------------------------- helpers
def scenario(d: Path, name: str = "p3", duration: float = 0.3, offset: str = "[-0.1, 0.1, 0.0]") -> Path:
    return write_planar3r_scenario(d, name=name, duration=duration, offset=offset)


def snapshot(d: Path) -> dict[str, bytes | str]:
    """Every entry below ``d`` (files by bytes, links by target, folders by name)."""
    out: dict[str, bytes | str] = {}
    if not os.path.lexists(d):
        return out
    for root, dirs, files in os.walk(d):
        for n in dirs + files:
            p = Path(root) / n
            rel = str(p.relative_to(d))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "<dir>"
            else:
                out[rel] = p.read_bytes()
    return out


def cli(argv: list[str], cwd: Path | None = None) -> tuple[int, str]:
    """``ftcontrol argv`` in this process: (exit status, stderr)."""
    from ftcontrol.cli import main

    err, old = io.StringIO(), Path.cwd()
    saved = {s: signal.getsignal(s) for s in SIGS}
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        os.chdir(old)
        for s, h in saved.items():
            signal.signal(s, h)
    return code, err.getvalue()


def refused(code: int, err: str) -> str | None:
    if code != 2:
        return f"exit {code}, not 2: {err.strip()[-200:]}"
    if err.count("\n") != 1 or not err.startswith("ftcontrol: error:") or "Traceback" in err:
        return f"not one error line: {err.strip()[-300:]}"
    return None


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def content(d: Path) -> list[tuple[tuple[str, str], ...]]:
    from ftcontrol.experiments.campaign.store import read_results

    return sorted(tuple((k, v) for k, v in r.items() if k not in TIMING) for r in read_results(d / "results.csv"))


def commands(sc: Path) -> dict[str, list[str]]:
    return {
        "run": ["run", str(sc), "--no-log"],
        "compare": ["compare", str(sc), "--strategies", "min-norm", "--no-log"],
        "campaign": ["campaign", str(sc), *CAMPAIGN],
        "figures": ["figures", "--resolution", "5"],
    }


def home(d: Path, rng: random.Random) -> Path:
    """A home-like folder, with a random selection of what a user keeps there."""
    d.mkdir(parents=True, exist_ok=True)
    things: list[tuple[str, bytes]] = [
        (".ssh/id_rsa", b"secret key"), (".bashrc", b"alias ll='ls -l'"), (".git/HEAD", b"ref: refs/heads/main"),
        ("thesis.md", b"# thesis"), ("data.csv", b"a,b\n1,2\n"), ("photos/cat.png", b"\x89PNG cat"),
        ("results.json", b"{}"), ("notes/summary.json", b"{}"), ("plot.svg", b"<svg/>"), ("paper.pdf", b"%PDF"),
        (".config/app/settings.json", b"{}"), ("run.rrd.bak", b"rrd"),
    ]
    for rel, data in rng.sample(things, rng.randint(3, len(things))):
        p = d / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return d


# ---------------------------------------------------------------------------- output-folder security
def security_attacks(rng: random.Random) -> list[Attack]:
    attacks: list[Attack] = []
    layouts = ["home", "home+marker", "dot", "link", "named summary.json", "sub-folder named summary.json",
               "user file in a strategy folder", "marker is a link", "strategy folder is a link"]

    def force(command: str, layout: str, seed: int) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            from ftcontrol.io.outdir import MARKER

            r = random.Random(seed)
            sc = scenario(d / "sc")
            target = d / ("summary.json" if layout == "named summary.json" else "t")
            out, cwd = str(target), None
            if layout in ("home", "home+marker", "dot", "link", "named summary.json", "marker is a link"):
                home(target, r)
            if layout == "home+marker":
                (target / MARKER).touch()
            elif layout == "dot":
                out, cwd = ".", target
            elif layout == "link":
                (d / "link").symlink_to(target)
                out = str(d / "link")
            elif layout == "marker is a link":
                (d / "elsewhere").write_text("")
                (target / MARKER).symlink_to(d / "elsewhere")
            elif layout == "sub-folder named summary.json":
                target.mkdir()
                (target / MARKER).touch()
                (target / "summary.json").mkdir()
                (target / "summary.json" / "notes.txt").write_text("mine")
            elif layout in ("user file in a strategy folder", "strategy folder is a link"):
                code, err = cli([*commands(sc)["compare"], "--out", str(target)])
                if code != 0:
                    return f"set-up failed: {err}"
                if layout == "user file in a strategy folder":
                    (target / "min-norm" / "notes.txt").write_text("mine")
                else:
                    home(d / "away", r)
                    shutil.rmtree(target / "min-norm")
                    (target / "min-norm").symlink_to(d / "away")
            before = snapshot(d)
            why = refused(*cli([*commands(sc)[command], "--out", out, "--force"], cwd=cwd))
            if why is None and snapshot(d) != before:
                why = "the folder changed"
            return why
        return attack

    for layout in layouts:
        for command in ("run", "compare", "campaign", "figures"):
            attacks.append(Attack("output-folder security", f"--force {command}: {layout}", force(command, layout,
                                                                                                 rng.randrange(1 << 30))))

    def planted(name: str, how: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc")
            out = d / "c"
            code, err = cli(["campaign", str(sc), *CAMPAIGN, "--out", str(out)])
            if code != 0:
                return f"set-up failed: {err}"
            victim = d / "victim.txt"
            victim.write_text("precious\n")
            res = out / "results.csv"
            res.write_text("".join(res.read_text().splitlines(keepends=True)[:-1]))  # a cell to redo
            if os.path.lexists(out / name):
                (out / name).unlink()
            (out / name).symlink_to(victim)
            before = snapshot(d)
            argv = ["campaign", str(sc), *CAMPAIGN, "--out", str(out)] + (["--resume"] if how == "resume" else ["--force"])
            why = refused(*cli(argv))
            if why is None and snapshot(d) != before:
                why = "something changed"
            return why
        return attack

    for name in (".lock", "results.csv", "campaign.json", "report.md", "report.json", "heatmap_min-norm.png",
                 ".ftcontrol-output"):
        for how in ("resume", "force"):
            attacks.append(Attack("output-folder security", f"planted link {name} + --{how}", planted(name, how)))

    def empty_out(command: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc")
            before = snapshot(d)
            why = refused(*cli([*commands(sc)[command], "--out", ""], cwd=d))
            return why or ("something was written" if snapshot(d) != before else None)
        return attack

    for command in ("run", "compare", "campaign", "figures"):
        attacks.append(Attack("output-folder security", f'{command} --out ""', empty_out(command)))

    def latest(kind: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc")
            base = d / "runs" / "p3"
            base.mkdir(parents=True)
            if kind == "file":
                (base / "latest").write_text("my notes")
            else:
                (base / "latest").mkdir()
                (base / "latest" / "mine.txt").write_text("mine")
            before = snapshot(base / "latest")
            code, err = cli(["run", str(sc), "--no-log"], cwd=d)
            if code != 0:
                return f"run failed: {err}"
            return None if snapshot(base / "latest") == before and not (base / "latest").is_symlink() else "replaced"
        return attack

    attacks += [Attack("output-folder security", f"runs/<name>/latest is a {k}", latest(k)) for k in ("file", "folder")]

    def foreign_resume(kind: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc")
            target = home(d / "t", random.Random(1))
            if kind == "campaign.json only":
                (target / "campaign.json").write_text("{}")
            before = snapshot(d)
            why = refused(*cli(["campaign", str(sc), *CAMPAIGN, "--out", str(target), "--resume"]))
            return why or ("something was written" if snapshot(d) != before else None)
        return attack

    attacks += [Attack("output-folder security", f"--resume into a foreign folder ({k})", foreign_resume(k))
                for k in ("plain", "campaign.json only")]
    return attacks


# ---------------------------------------------------------------------------- campaign damage and concurrency
_REF: dict[str, Path] = {}


def reference(d: Path, which: str = "a") -> tuple[Path, Path]:
    """The undamaged campaign of scenario ``which`` (made once per harness run)."""
    if which not in _REF:
        base = Path(tempfile.mkdtemp(prefix=f"ref-{which}-"))
        sc = scenario(base / "sc", offset="[-0.1, 0.1, 0.0]" if which == "a" else "[-0.12, 0.05, 0.0]")
        code, err = cli(["campaign", str(sc), "--strategies", "min-norm,relative-gradient", "--times", "2",
                         "--out", str(base / "c")])
        assert code == 0, err
        _REF[which] = base
    base = _REF[which]
    return base / "sc" / "p3.toml", base / "c"


DAMAGES = ["torn_with_newline", "torn_no_newline", "garbage", "binary", "duplicated", "edited_value", "no_header",
           "deleted_row", "emptied", "truncated_header", "crlf", "swapped_checksums", "reordered", "blank_lines"]


def damage(text: str, how: str, rng: random.Random) -> str:
    lines = text.splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    k = rng.randrange(len(rows))
    if how == "torn_with_newline":
        return header + "".join(rows[:k]) + rows[k][: len(rows[k]) // 2] + "\n" + "".join(rows[k + 1:])
    if how == "torn_no_newline":
        return header + "".join(rows[:-1]) + rows[-1][: rng.randint(1, len(rows[-1]) - 2)]
    if how == "garbage":
        return header + "".join(rows[:k]) + "x,y,z,garbage\n" + "".join(rows[k:])
    if how == "binary":
        return header + "".join(rows[:k]) + "\x00\xff\xfe binary\n" + "".join(rows[k:])
    if how == "duplicated":
        return header + "".join(rows) + rows[k]
    if how == "edited_value":
        r = rows[k]
        i = rng.randrange(len(r) // 2, len(r) - 20)
        r = r[:i] + ("7" if r[i] != "7" else "3") + r[i + 1:]
        return header + "".join(rows[:k]) + r + "".join(rows[k + 1:])
    if how == "no_header":
        return "".join(rows)
    if how == "deleted_row":
        return header + "".join(rows[:k] + rows[k + 1:])
    if how == "emptied":
        return ""
    if how == "truncated_header":
        return header[: len(header) // 2] + "\n" + "".join(rows)
    if how == "crlf":
        return header + "".join(r.replace("\n", "\r\n") if i == k else r for i, r in enumerate(rows))
    if how == "swapped_checksums":
        a, b = rows[0].rstrip("\n").rsplit(",", 1), rows[-1].rstrip("\n").rsplit(",", 1)
        return header + a[0] + "," + b[1] + "\n" + "".join(rows[1:-1]) + b[0] + "," + a[1] + "\n"
    if how == "reordered":
        rows = rows[:]
        rng.shuffle(rows)
        return header + "".join(rows)
    if how == "blank_lines":
        return header + "\n\n" + "".join(rows) + "\n"
    raise AssertionError(how)


def campaign_attacks(rng: random.Random) -> list[Attack]:
    attacks: list[Attack] = []
    cat = "campaign damage and concurrency"
    ref_args = ["--strategies", "min-norm,relative-gradient", "--times", "2"]

    def resume_damaged(how: str, seed: int) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc, ref = reference(d)
            out = d / "c"
            shutil.copytree(ref, out)
            res = out / "results.csv"
            res.write_bytes(damage(res.read_text(), how, random.Random(seed)).encode("utf-8", "surrogateescape"))
            code, err = cli(["campaign", str(sc), *ref_args, "--out", str(out), "--resume"])
            if code != 0:
                return f"resume exit {code}: {err[-200:]}"
            return None if content(out) == content(ref) else "rows differ from the undamaged campaign"
        return attack

    for how in DAMAGES:
        for _ in range(3):
            attacks.append(Attack(cat, f"results.csv {how}", resume_damaged(how, rng.randrange(1 << 30))))

    def foreign(kind: str, seed: int) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc, ref = reference(d)
            _, other = reference(d, "b")
            out = d / "c"
            shutil.copytree(ref, out)
            r = random.Random(seed)
            mine = (out / "results.csv").read_text().splitlines(keepends=True)
            theirs = (other / "results.csv").read_text().splitlines(keepends=True)
            if kind == "whole file":
                text = "".join(theirs)
            elif kind == "some rows replaced":
                rows = mine[1:]
                for i in r.sample(range(len(rows)), r.randint(1, len(rows))):
                    rows[i] = theirs[1 + i]
                text = mine[0] + "".join(rows)
            elif kind == "appended":
                text = "".join(mine[:-1]) + "".join(theirs[1:])  # this campaign's last row missing, theirs added
            else:  # "foreign rows first": theirs win a first-row-wins reader
                text = mine[0] + "".join(theirs[1:]) + "".join(mine[1:])
            (out / "results.csv").write_text(text)
            code, err = cli(["campaign", str(sc), *ref_args, "--out", str(out), "--resume"])
            if code != 0:
                return f"resume exit {code}: {err[-200:]}"
            return None if content(out) == content(ref) else "another campaign's rows were kept"
        return attack

    for kind in ("whole file", "some rows replaced", "appended", "foreign rows first"):
        for _ in range(3):
            attacks.append(Attack(cat, f"foreign rows: {kind}", foreign(kind, rng.randrange(1 << 30))))

    def manifest(field: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc, ref = reference(d)
            out = d / "c"
            shutil.copytree(ref, out)
            man = json.loads((out / "campaign.json").read_text())
            if field == "garbage":
                (out / "campaign.json").write_text("{not json")
            elif field == "list":
                (out / "campaign.json").write_text("[1, 2]")
            elif field == "deleted":
                (out / "campaign.json").unlink()
            else:
                man[field] = {"scenario_sha256": "0" * 64, "model_sha256": "1" * 64, "ftcontrol_version": "0.0.0",
                              "arguments": {**man["arguments"], "seed": 99}}[field]
                (out / "campaign.json").write_text(json.dumps(man))
            before = snapshot(out)
            why = refused(*cli(["campaign", str(sc), *ref_args, "--out", str(out), "--resume"]))
            return why or ("the folder changed" if snapshot(out) != before else None)
        return attack

    for field in ("scenario_sha256", "model_sha256", "ftcontrol_version", "arguments", "garbage", "list", "deleted"):
        attacks.append(Attack(cat, f"campaign.json {field} changed", manifest(field)))

    def changed_arguments(extra: list[str]) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc, ref = reference(d)
            out = d / "c"
            shutil.copytree(ref, out)
            before = snapshot(out)
            why = refused(*cli(["campaign", str(sc), *extra, "--out", str(out), "--resume"]))
            return why or ("the folder changed" if snapshot(out) != before else None)
        return attack

    for extra in (["--strategies", "min-norm", "--times", "2"], [*ref_args, "--seed", "3"], [*ref_args, "--seeds", "2"],
                  [*ref_args, "--failures", "2"], ["--strategies", "min-norm,relative-gradient", "--times", "3"]):
        attacks.append(Attack(cat, f"resume with other arguments {' '.join(extra[-2:])}", changed_arguments(extra)))

    def locked(command: str, flag: str) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            from ftcontrol.io.outdir import OutputLock

            sc, ref = reference(d)
            out = d / "c"
            shutil.copytree(ref, out)
            argv = {"run": ["run", str(sc), "--no-log"], "compare": ["compare", str(sc), "--no-log", "--strategies",
                                                                    "min-norm"],
                    "campaign": ["campaign", str(sc), *ref_args], "figures": ["figures", "--resolution", "5"]}[command]
            with OutputLock(out):
                before = snapshot(out)
                why = refused(*cli([*argv, "--out", str(out), *flag.split()]))
                if why is None and snapshot(out) != before:
                    why = "the folder changed"
            return why
        return attack

    for command in ("run", "compare", "campaign", "figures"):
        for flag in ("--force", ""):
            attacks.append(Attack(cat, f"{command} {flag or '(no flag)'} on a locked campaign folder", locked(command, flag)))
    attacks.append(Attack(cat, "campaign --resume on a locked folder", lambda d: _locked_resume(d, ref_args)))

    pairs = [("run", "run"), ("compare", "compare"), ("campaign", "campaign"), ("run", "compare"), ("figures", "figures"),
             ("campaign", "run"), ("resume", "resume"), ("figures", "run")]
    for a, b in pairs:
        for k in range(2):
            attacks.append(Attack(cat, f"{a} and {b} together on one folder #{k}", together(a, b, rng.uniform(0, 0.3)),
                                  subprocess=True))
    return attacks


def _locked_resume(d: Path, ref_args: list[str]) -> str | None:
    from ftcontrol.io.outdir import OutputLock

    sc, ref = reference(d)
    out = d / "c"
    shutil.copytree(ref, out)
    with OutputLock(out):
        before = snapshot(out)
        why = refused(*cli(["campaign", str(sc), *ref_args, "--out", str(out), "--resume"]))
        return why or ("the folder changed" if snapshot(out) != before else None)


def together(a: str, b: str, stagger: float) -> Callable[[Path], str | None]:
    def attack(d: Path) -> str | None:
        sc = scenario(d / "sc", duration=1.0)
        out = d / "o"
        argv = {"run": ["run", str(sc)], "compare": ["compare", str(sc), "--strategies", "min-norm,relative-gradient"],
                "campaign": ["campaign", str(sc), *CAMPAIGN], "figures": ["figures", "--resolution", "21"],
                "resume": ["campaign", str(sc), *CAMPAIGN, "--resume"]}
        if a == "resume":
            code = subprocess.run([sys.executable, "-m", "ftcontrol.cli", *argv["campaign"], "--out", str(out)], env=env(),
                                  capture_output=True, text=True, timeout=300).returncode
            if code != 0:
                return "set-up failed"
            res = out / "results.csv"
            res.write_text("".join(res.read_text().splitlines(keepends=True)[:-2]))
        procs = []
        for i, cmd in enumerate((a, b)):
            if i:
                time.sleep(stagger)
            procs.append(subprocess.Popen([sys.executable, "-m", "ftcontrol.cli", *argv[cmd], "--out", str(out)], cwd=d,
                                          env=env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE))
        res2 = [p.communicate(timeout=300) for p in procs]
        codes = [p.returncode for p in procs]
        if sorted(codes) != [0, 2]:
            if a == "resume" and codes == [0, 0]:
                return "both resumed"
            return f"exit statuses {codes}: {[e[-200:] for _, e in res2]}"
        loser_err = res2[codes.index(2)][1]
        if loser_err.count("\n") != 1 or not loser_err.startswith("ftcontrol: error:"):
            return f"the refused one said: {loser_err[-300:]}"
        winner = (a, b)[codes.index(0)]
        if winner == "run":
            s = json.loads((out / "summary.json").read_text())
            if s["status"] != "complete" or not (out / "run.rrd").is_file():
                return "the winner's results are not whole"
        elif winner in ("campaign", "resume"):
            from ftcontrol.experiments.campaign.store import read_results

            if len(read_results(out / "results.csv")) != 4:
                return "the winner's rows are not whole"
        elif winner == "compare":
            for s in ("min-norm", "relative-gradient"):
                if json.loads((out / s / "summary.json").read_text())["status"] != "complete":
                    return "the winner's results are not whole"
        return None
    return attack


# ---------------------------------------------------------------------------- signals
TRIGGERS = ["ftcontrol.errors", "typing", "ftcontrol.io.signals", "argparse", "numpy", "rich", "scipy", "mujoco",
            "mujoco._enums", "mujoco._functions", "qpsolvers", "mink", "numba", "ftcontrol.control",
            "ftcontrol.sim.simulation", "ftcontrol.experiments.runner", "pydantic", "tomllib"]

_FINAL = """
import os, signal, sys
from ftcontrol.experiments import runner
real = runner.summary_of
def summary_of(sim, rec, status=None):
    if status is None:
        os.kill(os.getpid(), signal.SIG{sig})
        {second}
    return real(sim, rec, status)
runner.summary_of = summary_of
sys.argv = ["ftcontrol", *sys.argv[1:]]
from ftcontrol.cli import main
sys.exit(main())
"""


def interrupted_ok(proc: subprocess.Popen[str] | subprocess.CompletedProcess[str], err: str, sig: signal.Signals,
                   out: Path | None = None) -> str | None:
    if proc.returncode != STATUS[sig]:
        return f"exit {proc.returncode}, not {STATUS[sig]}: {err.strip()[-300:]}"
    if "Traceback" in err or "Error" in err:
        return f"error output: {err.strip()[-300:]}"
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("ftcontrol:")]
    if len(lines) != 1 or not lines[0].startswith("ftcontrol: interrupted"):
        return f"not one interrupted line: {err.strip()[-300:]}"
    if out is not None and (out / "summary.json").is_file():
        try:
            status = json.loads((out / "summary.json").read_text())["status"]
        except (OSError, ValueError, KeyError) as exc:
            return f"summary.json unreadable: {exc}"
        line = lines[0]
        if "incomplete" in line and status == "complete":
            return "the line says incomplete, summary.json says complete"
        if "complete results" in line and status != "complete":
            return f"the line says complete, summary.json says {status}"
        if "summary marked" in line and f"summary marked {status}" not in line:
            return f"the line and summary.json ({status}) disagree: {line}"
    return None


def _status(folder: Path) -> str | None:
    try:
        return str(json.loads((folder / "summary.json").read_text())["status"])
    except (OSError, ValueError, KeyError):
        return None


def wait(proc: subprocess.Popen[str], timeout: float = 30.0) -> tuple[str, str] | None:
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(OSError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None


def _caught(pid: int) -> bool:
    """Whether the process catches SIGTERM and SIGHUP (ftcontrol's handlers are in place)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                mask = int(line.split()[1], 16)
                return bool(mask >> (signal.SIGTERM - 1) & 1 and mask >> (signal.SIGHUP - 1) & 1)
    except (OSError, ValueError):
        pass
    return False


def imported_at_start_up(modules: list[str]) -> list[str]:
    """The ``modules`` that ``ftcontrol run`` imports (``python -X importtime`` of a short run)."""
    d = Path(tempfile.mkdtemp(prefix="imports-"))
    try:
        sc = scenario(d / "sc")
        r = subprocess.run([sys.executable, "-X", "importtime", "-m", "ftcontrol.cli", "run", str(sc), "--no-log", "--out",
                            str(d / "o")], env=env(), capture_output=True, text=True, timeout=300)
        names = {ln.rsplit("|", 1)[-1].strip() for ln in r.stderr.splitlines() if ln.startswith("import time:")}
        return [m for m in modules if m in names]
    finally:
        shutil.rmtree(d, ignore_errors=True)


STARTUP_WINDOW: list[float] = []  # seconds from the first line of code to ftcontrol's handlers


def signal_attacks(rng: random.Random) -> list[Attack]:
    attacks: list[Attack] = []
    cat = "signals"

    def at_import(module: str, sig: signal.Signals, script: bool) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc", duration=600.0)
            code = signal_hook_script(module, sig.name[3:], str(d / "bin" / "ftcontrol"), script=script)
            proc = subprocess.Popen([sys.executable, "-c", code, "run", str(sc), "--out", str(d / "o")], cwd=d, env=env(),
                                    text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
            res = wait(proc, 120)
            if res is None:
                return "hung (or the import never happened)"
            return interrupted_ok(proc, res[1], sig, d / "o")
        return attack

    for module in imported_at_start_up(TRIGGERS):
        for sig in SIGS:
            for script in (True, False):
                attacks.append(Attack(cat, f"{sig.name} at import {module} ({'script' if script else '-m'})",
                                      at_import(module, sig, script), subprocess=True))

    def timed_start(sig: signal.Signals, delay: float) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc", duration=600.0)
            (d / "bin").mkdir()
            script = d / "bin" / "ftcontrol"  # the script pip writes, with a first line telling when code starts
            script.write_text("import sys\nsys.stderr.write('started\\n'); sys.stderr.flush()\nimport re\n"
                              "from ftcontrol.cli import main\nif __name__ == '__main__':\n    sys.exit(main())\n")
            proc = subprocess.Popen([sys.executable, str(script), "run", str(sc), "--out", str(d / "o")], cwd=d, env=env(),
                                    text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
            assert proc.stderr is not None
            if proc.stderr.readline() != "started\n":
                return "no start"
            t0 = time.monotonic()
            while not _caught(proc.pid) and time.monotonic() - t0 < 5:
                time.sleep(0.0002)
            STARTUP_WINDOW.append(time.monotonic() - t0)
            time.sleep(delay)
            proc.send_signal(sig)
            res = wait(proc, 60)
            if res is None:
                return "hung"
            return interrupted_ok(proc, res[1], sig, d / "o")
        return attack

    for _ in range(60):
        sig = rng.choice(SIGS)
        delay = rng.choice([0.0, rng.uniform(0, 0.01), rng.uniform(0, 0.3), rng.uniform(0, 2.0)])
        attacks.append(Attack(cat, f"{sig.name} {delay:.4f} s after the handlers", timed_start(sig, delay), subprocess=True))

    def during(command: str, sig: signal.Signals, delay: float, workers: int, group: bool) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc", duration=8.0 if command != "campaign" else 1.5)
            out = d / "o"
            argv = {"run": ["run", str(sc)], "compare": ["compare", str(sc), "--strategies", "min-norm,relative-gradient",
                                                         "--workers", str(workers)],
                    "campaign": ["campaign", str(sc), "--strategies", "min-norm", "--times", "2", "--workers", str(workers)]}
            proc = subprocess.Popen([sys.executable, "-m", "ftcontrol.cli", *argv[command], "--out", str(out)], cwd=d,
                                    env=env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    start_new_session=True)
            time.sleep(delay)
            if group:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, sig)
            else:
                proc.send_signal(sig)
            res = wait(proc, 45)
            if res is None:
                return "hung"
            if proc.returncode == 0:
                return None  # finished before the signal arrived
            why = interrupted_ok(proc, res[1], sig, out if command == "run" else None)
            if why is None and command == "campaign" and (out / "campaign.json").is_file():  # resume to the whole rows
                r = subprocess.run([sys.executable, "-m", "ftcontrol.cli", *argv[command], "--out", str(out), "--resume"],
                                   cwd=d, env=env(), text=True, capture_output=True, timeout=300)
                if r.returncode != 0:
                    return f"resume failed: {r.stderr[-200:]}"
                ref = d / "ref"
                r = subprocess.run([sys.executable, "-m", "ftcontrol.cli", *argv[command], "--out", str(ref)], cwd=d,
                                   env=env(), text=True, capture_output=True, timeout=300)
                if r.returncode != 0 or content(out) != content(ref):
                    return "resumed rows differ from an uninterrupted campaign"
            if why is None and out.is_dir():
                left = [p.name for p in out.rglob("*") if ".tmp" in p.name]
                # run.partial.rrd only beside a summary still "running": a worker killed after the grace
                # (stop_pool's SIGKILL), whose contract is a SIGKILL's (docs/reliability.md: readable up to its last chunk)
                left += [str(p) for p in out.rglob("run.partial.rrd") if _status(p.parent) != "running"]
                if left:
                    return f"temporary files left: {left}"
            return why
        return attack

    for _ in range(24):
        sig = rng.choice(SIGS)
        attacks.append(Attack(cat, f"{sig.name} during run", during("run", sig, rng.uniform(0.5, 6.0), 1, False),
                              subprocess=True))
    for _ in range(24):
        sig, workers, group = rng.choice(SIGS), rng.choice([1, 2]), rng.random() < 0.5
        attacks.append(Attack(cat, f"{sig.name} during compare ({workers} worker(s){', to the group' if group else ''})",
                              during("compare", sig, rng.uniform(0.5, 8.0), workers, group), subprocess=True))
    for _ in range(10):
        sig, workers = rng.choice(SIGS), rng.choice([1, 2])
        attacks.append(Attack(cat, f"{sig.name} during campaign ({workers} worker(s))",
                              during("campaign", sig, rng.uniform(1.0, 6.0), workers, False), subprocess=True))

    def final(sig: signal.Signals, twice: bool) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc", duration=0.5)
            second = f"os.kill(os.getpid(), signal.SIG{sig.name[3:]})" if twice else "pass"
            code = _FINAL.format(sig=sig.name[3:], second=second)
            proc = subprocess.Popen([sys.executable, "-c", code, "run", str(sc), "--out", str(d / "o")], cwd=d, env=env(),
                                    text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
            res = wait(proc, 60)
            if res is None:
                return "hung"
            return interrupted_ok(proc, res[1], sig, d / "o")
        return attack

    for sig in SIGS:
        for twice in (False, True):
            attacks.append(Attack(cat, f"{sig.name} during the final writes{' (twice)' if twice else ''}", final(sig, twice),
                                  subprocess=True))

    def double(sig: signal.Signals, gap: float) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            sc = scenario(d / "sc", duration=600.0)
            out = d / "o"
            proc = subprocess.Popen([sys.executable, "-m", "ftcontrol.cli", "run", str(sc), "--out", str(out)], cwd=d,
                                    env=env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    start_new_session=True)
            t0 = time.monotonic()
            while not (out / "summary.json").is_file() and time.monotonic() - t0 < 60:
                time.sleep(0.05)
            time.sleep(0.5)
            proc.send_signal(sig)
            time.sleep(gap)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(sig)
            res = wait(proc, 45)
            if res is None:
                return "hung"
            return interrupted_ok(proc, res[1], sig, out)
        return attack

    for _ in range(6):
        attacks.append(Attack(cat, "double signal during run", double(rng.choice(SIGS), rng.uniform(0.0, 0.3)),
                              subprocess=True))

    def pool(frac: float, workers: int) -> Callable[[Path], str | None]:
        def attack(d: Path) -> str | None:
            script = d / "pool.py"
            script.write_text(pool_stop_script(fraction=frac, workers=workers))
            proc = subprocess.Popen([sys.executable, str(script)], cwd=d, env=env(), text=True, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, start_new_session=True)
            res = wait(proc, 40)
            if res is None:
                return "hung at exit"
            return None if proc.returncode == 0 and res[0] == "stopped\n" else f"exit {proc.returncode}: {res[1][-200:]}"
        return attack

    for frac, workers in ((0.1, 1), (0.5, 1), (0.9, 1), (0.5, 2), (0.3, 2)):
        attacks.append(Attack(cat, f"worker stopped at {frac:.0%} of its result ({workers} workers)", pool(frac, workers),
                              subprocess=True))
    return attacks


# ---------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2, help="subprocess attacks run at once")
    ap.add_argument("--only", choices=["security", "campaign", "signals"])
    args = ap.parse_args()
    rng = random.Random(args.seed)
    attacks: list[Attack] = []
    if args.only in (None, "security"):
        attacks += security_attacks(rng)
    if args.only in (None, "campaign"):
        attacks += campaign_attacks(rng)
    if args.only in (None, "signals"):
        attacks += signal_attacks(rng)
    work = Path(tempfile.mkdtemp(prefix="attacks-"))
    results: dict[str, list[tuple[str, str | None]]] = {}

    def one(i: int, a: Attack) -> tuple[Attack, str | None]:
        d = work / f"a{i:04d}"
        d.mkdir()
        try:
            why = a.run(d)
        except Exception as exc:  # the harness's own failure counts as a break, to be looked at
            why = f"harness: {type(exc).__name__}: {exc}"
        shutil.rmtree(d, ignore_errors=True)
        return a, why

    t0 = time.monotonic()
    inproc = [(i, a) for i, a in enumerate(attacks) if not a.subprocess]
    sub = [(i, a) for i, a in enumerate(attacks) if a.subprocess]
    done = [one(i, a) for i, a in inproc]
    with ThreadPoolExecutor(max(1, args.jobs)) as ex:
        done += list(ex.map(lambda ia: one(*ia), sub))
    for a, why in done:
        results.setdefault(a.category, []).append((a.name, why))
    print(f"attacks (seed {args.seed}, {time.monotonic() - t0:.0f} s):")
    print("| category | tried | held | broke |\n|---|---|---|---|")
    for cat, rs in results.items():
        broke = [r for r in rs if r[1] is not None]
        print(f"| {cat} | {len(rs)} | {len(rs) - len(broke)} | {len(broke)} |")
    if STARTUP_WINDOW:
        w = sorted(STARTUP_WINDOW)
        print(f"from the first line of code to ftcontrol's handlers: median {w[len(w) // 2] * 1e3:.1f} ms, "
              f"max {w[-1] * 1e3:.1f} ms ({len(w)} starts)")
    for cat, rs in results.items():
        for name, why in rs:
            if why is not None:
                print(f"BROKE [{cat}] {name}: {why}")
    for base in _REF.values():
        shutil.rmtree(base, ignore_errors=True)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
