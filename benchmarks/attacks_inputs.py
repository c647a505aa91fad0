"""Adversarial attacks on ftcontrol's inputs: scenario mutations, command lines, determinism
and numerics (issue 20). Every attack runs the real ``ftcontrol`` command line in this
process (``ftcontrol.cli.main``, stdout and stderr captured at the file-descriptor level, so
that text MuJoCo prints from C is seen too) or the library, and is judged:

* **held**: exit status 2 with exactly one line ``ftcontrol: error: ...`` on stderr (and no
  result that says complete left behind), or a valid complete result (exit 0; strict JSON
  where JSON is printed, ``"status": "complete"``, every campaign row complete or marked);
* **broke**: a traceback (an exception out of ``main``), any other exit status, more than one
  error line, a raw MuJoCo warning on the terminal or a ``MUJOCO_LOG.TXT``, non-strict JSON,
  a hang (120 s), or a diverged or empty run reported complete.

Run: ``PYTHONPATH=. python benchmarks/attacks_inputs.py`` (about 10 minutes on 2 cores;
``--only CATEGORY`` runs one category, ``--json OUT`` writes every verdict). Exit status 1
if anything broke.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import signal
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from harness import PLANAR3R, planar3r_scenario_text  # noqa: E402  (tests/harness.py)

TIMEOUT = 120
CATEGORIES = ("scenario mutations", "command lines", "determinism and numerics")


class Hang(Exception):
    """An attack ran longer than :data:`TIMEOUT`."""


@dataclass
class Outcome:
    code: int | None
    out: str
    err: str
    exc: str = ""


@dataclass
class Verdict:
    category: str
    name: str
    held: bool
    why: str = ""


@dataclass
class Attack:
    category: str
    name: str
    run: Callable[[Path], str | None]  # returns None (held) or why it broke
    tags: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------- running one command
@contextlib.contextmanager
def _captured() -> Iterator[dict[str, str]]:
    """fd 1 and 2 (and sys.stdout / sys.stderr) into temporary files."""
    box: dict[str, str] = {}
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile("w+b") as fo, tempfile.TemporaryFile("w+b") as fe:
        os.dup2(fo.fileno(), 1)
        os.dup2(fe.fileno(), 2)
        try:
            yield box
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            for f, k in ((fo, "out"), (fe, "err")):
                f.seek(0)
                box[k] = f.read().decode("utf-8", "replace")


def _alarm(signum: int, frame: Any) -> None:
    raise Hang()


def cli(argv: list[str]) -> Outcome:
    """``ftcontrol.cli.main(argv)`` with its output captured and a time limit."""
    import traceback

    from ftcontrol.cli import main

    code: int | None = None
    exc = ""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT)
    with _captured() as box:
        try:
            code = int(main(argv))
        except SystemExit as e:
            code = int(e.code) if isinstance(e.code, int) else (0 if e.code is None else 2)
        except Hang:
            exc = "hang"
        except BaseException as e:  # noqa: BLE001 - a traceback is what the attack looks for
            exc = "".join(traceback.format_exception_only(type(e), e)).strip()
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)
    return Outcome(code, box.get("out", ""), box.get("err", ""), exc)


def strict_json(text: str) -> Any:
    def refuse(c: str) -> None:
        raise ValueError(f"non-strict JSON constant {c}")

    return json.loads(text, parse_constant=refuse)


def judge(o: Outcome, *, out_dir: Path | None = None, json_out: bool = False, expect: str | None = None) -> str | None:
    """None when the outcome held, else why it broke (see the module docstring)."""
    if o.exc:
        return f"exception out of main: {o.exc[:200]}"
    text = o.out + o.err
    if "Traceback" in text:
        return "traceback printed"
    if any(ln.startswith("WARNING: ") for ln in text.splitlines()):  # MuJoCo's own handler prints "WARNING: ..."
        return "raw MuJoCo warning on the terminal"
    if Path("MUJOCO_LOG.TXT").exists():
        Path("MUJOCO_LOG.TXT").unlink()
        return "MUJOCO_LOG.TXT written"
    if o.code == 2:
        lines = [ln for ln in o.err.strip().splitlines() if ln.strip()]
        usage = [ln for ln in lines if not ln.startswith("usage:")]
        if len(usage) != 1 or not usage[0].startswith("ftcontrol: error: "):
            return f"exit 2 without exactly one error line: {o.err[:200]!r}"
        if expect == "ok":
            return f"a valid input refused: {usage[0][:200]}"
        if out_dir is not None and (out_dir / "summary.json").exists():
            s = json.loads((out_dir / "summary.json").read_text())
            if s.get("status") == "complete":
                return "an error left a summary that says complete"
        return None
    if o.code != 0:
        return f"exit status {o.code}: {o.err[-200:]!r}"
    if expect == "error":
        return "an invalid input accepted (exit 0)"
    if json_out:
        try:
            s = strict_json(o.out)
        except ValueError as e:
            return f"not strict JSON: {e}"
        if isinstance(s, dict) and "status" in s and (s["status"] != "complete" or not s.get("complete")):
            return f"exit 0 with status {s.get('status')!r}"
        if isinstance(s, dict) and "control_steps" in s and s["control_steps"] < 10:
            return f"exit 0 after {s['control_steps']} control steps"
    return _judge_folder(out_dir) if out_dir is not None else None


def _judge_folder(out: Path) -> str | None:
    """A run's, comparison's or campaign's folder after exit 0."""
    if (out / "summary.json").exists():
        s = strict_json((out / "summary.json").read_text())
        if s["status"] != "complete" or s["control_steps"] < 10:
            return f"summary says {s['status']} with {s['control_steps']} steps after exit 0"
    for sub in sorted(out.glob("*/summary.json")):
        s = strict_json(sub.read_text())
        if s["status"] != "complete":
            return f"{sub.parent.name}: summary says {s['status']} after exit 0"
    if (out / "results.csv").exists():
        rows = list(csv.DictReader((out / "results.csv").open()))
        rep = strict_json((out / "report.json").read_text())
        diverged = [r for r in rows if r["error"].startswith("diverged at t = ")]
        if rep.get("diverged_cells", 0) != len(diverged):
            return "report.json miscounts the diverged cells"
        for r in rows:
            if r["error"] and (r["complete"] == "true" or r["task_completed"] == "true"):
                return f"row {r['cell_id']} failed but says complete"
            if not r["error"] and r["complete"] != "true":
                return f"row {r['cell_id']} incomplete without an error"
    return None


# ---------------------------------------------------------------------------- scenario mutations
BASE = planar3r_scenario_text(name="attack", model="{model}", seed=0, duration=0.3, settle=0.1, strategy="relative-maximin",
                              rate=100.0, failures=[("j2", 0.15)])
"""The scenario every mutation starts from (``{model}``: the model file's path)."""

_BAD_NUM = ["nan", "inf", "-inf", "-1.0", "0.0", "1e300", "5e-324", '"1"', "true", "[1.0]", "{a = 1}"]
MUTATIONS: list[tuple[str, str, list[str]]] = [
    ("", "name", ['"../x"', '"a b"', '""', '".hidden"', '"' + "x" * 81 + '"', "3", "true", '"ok-name_1"']),
    ("", "seed", ["-1", str(2**40), '"0"', "1.5", "true", "0", "4294967295", "nan"]),
    ("", "description", ["3", '"multi\\nline"', '""', "[1]"]),
    ("", "extra_key", ["1"]),
    ("model", "path", ['""', '"a\\u0000b.xml"', '"a\\nb.xml"', '"missing.xml"', '"loop1.xml"', '"."', '"fifo.xml"',
                       '"/dev/null"', '"attack.toml"', "3", '"notxml.xml"', '"../' + "x/" * 50 + '"']),
    ("model", "site", ['""', '"nope"', '"e\\ne"', "3", "[]"]),
    ("model", "task", ["[0, 1]", "[]", "[0, 0]", "[9]", '["x", "y"]', '"x,y"', '""', '"pose"', "3", "[0.5]", "[-1]",
                       '["q"]', '"x,y,z,rx,ry,rz,x"', '"planar-xy"']),
    ("model", "scale", ["1e-300", "1e300", "nan", "inf", "-1.0", "0.0", '"1"', "1e-3", "1e3", "1.0"]),
    ("model", "joints", ["[]", '["j1"]', '["j9"]', '["j1", "j1"]', '"j1"', '["j1", "j2", "j3"]', '["j\\u0000"]']),
    ("model", "unknown", ["1"]),
    ("path", "type", ['"circle"', '"nope"', "3", '"hold"', '"waypoints"', '"figure-eight"']),
    ("path", "duration", [*_BAD_NUM, "1e9", "0.05", "0.09", "0.1", "86400.0"]),
    ("path", "offset", ["[1e308, 0, 0]", "[0, 0]", '"a"', "[nan, 0, 0]", "[0.0, 0.0, 0.0]", "[10.0, 0, 0]", "[[1, 2, 3]]"]),
    ("path", "settle", ["-1.0", "1e6", "nan", "0.0", '"0.1"', "inf"]),
    ("path", "tolerance", ["-1.0", "100.0", "nan", "0.0", '"0.005"', "1.0"]),
    ("path", "orientation_tolerance", ["-1.0", "10.0", "nan", "0.0"]),
    ("path", "recovery_window", ["-1.0", "nan", "1e9", "0.0", "0.05"]),
    ("path", "bogus", ["1"]),
    ("controller", "strategy", ['"nope"', "3", '""', '"min-norm"', '"pairwise-maximin"', '"relative-softmin"',
                                '"manipulability"']),
    ("controller", "rate", ["0.0", "1e-9", "5e-324", "1e7", "nan", '"100"', "1.0", "10.0", "33.3", "10000.0", "-5.0",
                            "true"]),
    ("controller", "solver", ['"nope"', "3", '"osqp"', '""']),
    ("controller", "gain", ["-1.0", "nan", "inf", '"1"', "1e300", "0.0"]),
    ("controller", "position_gain", ["-1.0", "nan", "1e300", "0.0", '"20"']),
    ("controller", "weights", ["[1.0, 2.0]", "[1.0, 2.0, nan]", "[-1.0, 1.0, 1.0]", '"1"', "[1.0, 1.0, 1.0]",
                               '[1, 1, "1"]']),
    ("controller", "velocity_limits", ["0.0", "-1.0", "[1.0, 2.0]", "nan", '"x"', "1e300", "2.0", "[1.0, 2.0, 3.0]"]),
    ("controller", "softmin_beta", ["0.0", "-1.0", "nan"]),
    ("controller", "limit_gain", ["0.0", "2.0", "nan"]),
    ("controller", "slack_weight", ["-1.0", "nan", "0.0"]),
    ("controller", "damping", ["-1.0", "nan"]),
    ("controller", "floor_avoidance", ['"no"', "1", "false"]),
    ("controller", "unknown", ["1"]),
    ("initial", "mode", ['"nope"', "3", '"keyframe"', '"optimize"']),
    ("initial", "q", ["[0.0, 0.0]", "[nan, 0.0, 0.0]", "[10.0, 0.0, 0.0]", '"x"', "[0.0, 1.5, -1.0]", '["0", 1, 1]']),
    ("initial", "key", ['"nope"', '""', "3", '"home"', '"a\\nb"']),
    ("initial", "noise", ["-0.1", "100.0", "nan", '"0.1"', "0.01"]),
    ("initial", "optimize_time", ["0.0", "-1.0", "1e9", "nan"]),
    ("initial", "optimize_starts", ["0", "1000000", "1.5"]),
    ("failures", "joint", ['"j9"', '""', "3", '"a\\u0000b"', '"j1"']),
    ("failures", "time", ["-1.0", "nan", "1e9", "0.4", '"0.1"', "0.0", "0.399"]),
    ("failures", "mode", ['"nope"', '"free"', "3"]),
    ("failures", "brake_on_detection", ['"no"', "1", "false", "true"]),
    ("failures", "detection_delay", ["-1.0", "nan", "1e9", '"0"', "0.05"]),
]
"""(table, key, TOML values): every value replaces (or adds) the key in :data:`BASE`."""

STRUCTURAL: dict[str, str] = {
    "toml syntax error": "name = \n[model",
    "empty file": "",
    "binary bytes": "\x00\x01\x02",
    "duplicate key": BASE + "name = \"again\"\n",
    "deep nesting": "x = " + "[" * 5000 + "]" * 5000 + "\n",
    "failures not an array": BASE.split("[[failures]]")[0] + "failures = 3\n",
    "same joint twice": BASE + '[[failures]]\njoint = "j2"\ntime = 0.2\n',
    "every joint fails": BASE + '[[failures]]\njoint = "j1"\ntime = 0.2\n[[failures]]\njoint = "j3"\ntime = 0.2\n',
    "free never braked": BASE + 'mode = "free"\nbrake_on_detection = false\ndetection_delay = 0.05\n',
    "unstable model (diverges)": "UNSTABLE",
    "no [model]": BASE.replace("[model]", "[modelx]"),
    "no [path]": BASE.replace("[path]", "[pathx]"),
    "missing duration": BASE.replace("duration = 0.3\n", ""),
}


def _set_key(text: str, table: str, key: str, value: str) -> str:
    lines = text.splitlines()
    header = "[[failures]]" if table == "failures" else f"[{table}]"
    if table == "":
        lines = [ln for ln in lines if not ln.startswith(f"{key} =")]
        return f"{key} = {value}\n" + "\n".join(lines) + "\n"
    out: list[str] = []
    inside = done = False
    for ln in lines:
        if ln.startswith("["):
            if inside and not done:
                out.append(f"{key} = {value}")
                done = True
            inside = ln.strip() == header
        if inside and ln.startswith(f"{key} ="):
            continue
        out.append(ln)
    if inside and not done:
        out.append(f"{key} = {value}")
    return "\n".join(out) + "\n"


def _scenario_attack(name: str, text: str, command: str) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        from conftest import UNSTABLE_ARM_XML

        (tmp / "fifo.xml").unlink(missing_ok=True)
        os.mkfifo(tmp / "fifo.xml")
        for a, b in (("loop1.xml", "loop2.xml"), ("loop2.xml", "loop1.xml")):
            if not (tmp / a).is_symlink():
                (tmp / a).symlink_to(tmp / b)
        (tmp / "notxml.xml").write_text("this is not XML")
        body = text
        if text == "UNSTABLE":
            (tmp / "unstable3r.xml").write_text(UNSTABLE_ARM_XML)
            body = BASE.format(model=(tmp / "unstable3r.xml").as_posix()).replace("rate = 100.0", "rate = 50.0")
        sc = tmp / "attack.toml"
        sc.write_bytes(body.encode("utf-8", "surrogateescape"))
        out = tmp / "out"
        argv = {"run": ["run", str(sc), "--no-log", "--json", "--out", str(out)],
                "compare": ["compare", str(sc), "--strategies", "min-norm", "--no-log", "--out", str(out)],
                "campaign": ["campaign", str(sc), "--strategies", "min-norm", "--joints", "j2", "--times", "1",
                             "--out", str(out)]}[command]
        return judge(cli(argv), out_dir=out, json_out=command == "run")

    return go


def scenario_attacks() -> list[Attack]:
    base = BASE.format(model=PLANAR3R.as_posix())
    texts: list[tuple[str, str]] = []
    for table, key, values in MUTATIONS:
        for v in values:
            texts.append((f"[{table}].{key} = {v}" if table else f"{key} = {v}", _set_key(base, table, key, v)))
    texts += [(k, v if v == "UNSTABLE" else v.format(model=PLANAR3R.as_posix()) if "{model}" in v else v)
              for k, v in STRUCTURAL.items()]
    # every mutation under run, and under compare or campaign in turn (both would double the time)
    return [Attack("scenario mutations", f"{cmd}: {name}", _scenario_attack(name, text, cmd))
            for i, (name, text) in enumerate(texts) for cmd in ("run", ("compare", "campaign")[i % 2])]


# ---------------------------------------------------------------------------- command lines
def _argv_attack(argv: Callable[[Path], list[str]], *, json_out: bool = False, expect: str | None = None,
                 out: str | None = None) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        return judge(cli(argv(tmp)), json_out=json_out, expect=expect, out_dir=None if out is None else tmp / out)

    return go


def _matrix(rows: int, cols: int, value: float | None = None, seed: int = 0) -> str:
    import numpy as np

    J = np.random.default_rng(seed).normal(size=(rows, cols)) if value is None else np.full((rows, cols), value)
    return ";".join(",".join(f"{x:.6g}" for x in r) for r in J)


def _files(tmp: Path) -> None:
    """The hostile files the command lines name."""
    if not (tmp / "fifo.csv").exists():
        os.mkfifo(tmp / "fifo.csv")
        os.mkfifo(tmp / "fifo.xml")
        (tmp / "loop1.csv").symlink_to(tmp / "loop2.csv")
        (tmp / "loop2.csv").symlink_to(tmp / "loop1.csv")
        (tmp / "loop1.xml").symlink_to(tmp / "loop2.xml")
        (tmp / "loop2.xml").symlink_to(tmp / "loop1.xml")
        (tmp / "dir.csv").mkdir()
        head = "a,d,alpha,theta\n"
        (tmp / "rows2000.csv").write_text(head + "0.1,0,0,0\n" * 2000)
        (tmp / "rows101.csv").write_text(head + "0.01,0,0.2,0\n" * 101)
        (tmp / "rows100.csv").write_text(head + "0.01,0,0.2,0\n" * 100)
        (tmp / "big.csv").write_text("#" + "x" * (2 << 20) + "\n" + head + "0.1,0,0,0\n")
        (tmp / "binary.csv").write_bytes(bytes(range(256)) * 10)
        (tmp / "noheader.csv").write_text("0.1,0,0,0\n")
        (tmp / "nocol.csv").write_text("a,d,alpha\n0.1,0,0\n")
        (tmp / "nan.csv").write_text(head + "nan,0,0,0\n")
        (tmp / "huge.csv").write_text(head + "1e300,0,0,0\n")
        (tmp / "empty.csv").write_text("")
        (tmp / "bom.csv").write_text("\ufeff" + head + "0.3,0,1.5707963,0\n0.3,0,0,0\n")
        (tmp / "nl\nname.csv").write_text(head + "0.3,0,0,0\n")
        (tmp / "plain.toml").write_text(BASE.format(model=PLANAR3R.as_posix()).replace(
            "[[failures]]\njoint = \"j2\"\ntime = 0.15\n", "").replace("duration = 0.3", "duration = 0.4"))
        (tmp / "noisy.toml").write_text((tmp / "plain.toml").read_text() + "noise = 0.01\n")


def command_attacks() -> list[Attack]:
    P = str(PLANAR3R)
    I14 = str(ROOT / "models" / "kuka_iiwa14.xml")
    DH = str(ROOT / "models" / "dh" / "kuka_iiwa14_dh.csv")
    A: list[tuple[str, Callable[[Path], list[str]], dict[str, Any]]] = []

    def add(name: str, argv: Callable[[Path], list[str]], **kw: Any) -> None:
        A.append((name, argv, kw))

    # analyze --jacobian
    jac = ["1,0,-1,0;0,1,0,-1", "1e154,1e154,1e154;1e154,-1e154,0", "1e-200,1e-200,1e-200;1e-200,-1e-200,0", "", ";",
           "1,2;3", "nan,1;1,1", "1,,2;3,4,5", "a,b", "1e6,1e6;1e6,-1e6", "1e6,1e6,1e6;1e6,-1e6,0", "1000001,0;0,1",
           "5", "1,2,3,4,5", "1;2;3", "0,0,0;0,0,0", "1,1,1;1,1,1", "inf,0;0,1", "1e309,0;0,1", "1 2 3;4 5 6",
           "1,2,3;4,5,6;", "-0,0,1;1,0,0", "1e-320,1,0;0,1,1", _matrix(60, 61, 9e5), _matrix(6, 7), _matrix(40, 60)]
    for j in jac:
        for extra in ([], ["--json"], ["--failures", "2", "--json"]):
            add(f"analyze --jacobian {j[:30]!r} {' '.join(extra)}", lambda t, j=j, e=extra: ["analyze", "--jacobian", j, *e],
                json_out="--json" in extra)
    for k in ("0", "-1", "1", "2", "3", "7", "8", "20", "a", "1.5"):
        add(f"analyze 6x7 --failures {k}", lambda t, k=k: ["analyze", "--jacobian", _matrix(6, 7), "--failures", k, "--json"],
            json_out=True)
    for k in ("3", "4", "20", "59", "60"):
        add(f"analyze 40x60 --failures {k}", lambda t, k=k: ["analyze", "--jacobian", _matrix(40, 60), "--failures", k, "--json"],
            json_out=True)
    # analyze MODEL
    models = [P, I14, "kuka_iiwa14.xml", "planar3r", "nope.xml", "a\x00b.xml", "a\nb.xml", "", ".", "/dev/null"]
    for m in models:
        add(f"analyze model {m!r}", lambda t, m=m: ["analyze", m, "--json"], json_out=True)
    for name in ("loop1.xml", "fifo.xml"):
        add(f"analyze model {name}", lambda t, n=name: (_files(t), ["analyze", str(t / n), "--json"])[1], json_out=True)
    opts = [["--task", ""], ["--task", "  "], ["--task", "pose"], ["--task", "x,y"], ["--task", "x,x"], ["--task", "q"],
            ["--task", "planar-xy"], ["--task", "x,y,\n"], ["--site", "nope"], ["--site", ""], ["--site", "e\x00"],
            ["--q", "0,1"], ["--q", "0,1,nan"], ["--q", "a,b,c"], ["--q", "0,1,1e300"], ["--q", "0,1.5,-1"],
            ["--scale", "1e-300"], ["--scale", "1e-3"], ["--scale", "1e3"], ["--scale", "1e4"], ["--scale", "0"],
            ["--scale", "nan"], ["--scale", "-inf"], ["--scale", "x"], ["--failures", "2"], ["--failures", "3"],
            ["--failures", "4"]]
    for o in opts:
        add(f"analyze planar3r {' '.join(o)!r}", lambda t, o=o: ["analyze", P, "--task", "planar-xy", *o, "--json"]
            if o[0] != "--task" else ["analyze", P, *o, "--json"], json_out=True)
    for task in ("pose", "position", "x,y,z", "rx", "x,y,z,rx,ry,rz,x", "[0, 1]", "0,1,2"):
        add(f"analyze iiwa14 --task {task!r}", lambda t, k=task: ["analyze", I14, "--task", k, "--json"], json_out=True)
    for q in ("0,0,0,0,0,0,0", "0,0,0,0,0,0", "1e3,0,0,0,0,0,0", "0,0,0,0,0,0,nan", "0.1,0.5,0.2,-1.0,0.3,0.8,0"):
        add(f"analyze iiwa14 --q {q!r}", lambda t, q=q: ["analyze", I14, "--task", "position", "--q", q, "--failures", "2",
                                                          "--json"], json_out=True)
    for site in ("ee", "nope", "", "ee\n"):
        add(f"analyze iiwa14 --site {site!r}", lambda t, s=site: ["analyze", I14, "--site", s, "--json"], json_out=True)
    # figures
    for r in ("-1", "0", "2", "3", "4", "5", "1002", "100000", str(10**12), "a", "3.5", ""):
        add(f"figures --resolution {r!r}", lambda t, r=r: ["figures", "--resolution", r, "--out", str(t / f"fig{r}")])
    # model from-dh
    tables = ["fifo.csv", "/dev/null", "/dev/zero", "dir.csv", "loop1.csv", "missing.csv", "rows2000.csv", "rows101.csv",
              "rows100.csv", "big.csv", "binary.csv", "noheader.csv", "nocol.csv", "nan.csv", "huge.csv", "empty.csv",
              "bom.csv", "nl\nname.csv", DH]
    for tb in tables:
        add(f"from-dh {tb!r}", lambda t, tb=tb: (_files(t), ["model", "from-dh", tb if tb.startswith("/") else str(t / tb),
                                                        "-o", str(t / "dh.xml")])[1])
    for target in ("fifo.xml", "dir.csv", "no/such/dir/x.xml", "ok.xml"):
        add(f"from-dh -o {target}", lambda t, g=target: (_files(t), ["model", "from-dh", DH, "-o", str(t / g)])[1])
    # run / compare / campaign options
    runs = [["--strategy", "nope"], ["--strategy", ""], ["--strategy", "min-norm"], ["--connect", "not a url"],
            ["--json"], ["--no-log", "--json"], ["--spawn", "--connect", "x"]]
    for o in runs:
        add(f"run {' '.join(o)!r}", lambda t, o=o: (_files(t), ["run", str(t / "plain.toml"), "--no-log", "--out",
                                                               str(t / "o"), *o])[1], json_out="--json" in o)
    camp = [["--seeds", "2", "--tasks", "2"], ["--seeds", "3"], ["--seeds", "0"], ["--seeds", "-1"], ["--seeds", "1001"],
            ["--tasks", "-1"], ["--tasks", "1001"], ["--times", "0"], ["--times", "1e9"], ["--times", "a"],
            ["--times", "-1"], ["--times", "nan"], ["--times", "0.1,nan"], ["--times", "0.1,0.1"], ["--workers", "0"],
            ["--workers", "-3"], ["--workers", "a"], ["--seed", "-1"], ["--seed", str(2**32)], ["--failures", "3"],
            ["--failures", "2", "--joints", "j1"], ["--joints", "j9"], ["--joints", ""], ["--joints", "j1,j1"],
            ["--modes", "x"], ["--modes", ""], ["--starts", "x"], ["--detection-delay", "nan"],
            ["--detection-delay", "-1"], ["--detection-delay", "inf"], ["--backend", "x"], ["--resume"],
            ["--strategies", "nope"], ["--strategies", ""], ["--seeds", "2", "--tasks", "1", "--starts", "local"]]
    for o in camp:
        add(f"campaign {' '.join(o)!r}", lambda t, o=o: (_files(t), ["campaign", str(t / "plain.toml"), "--strategies",
                                                                    "min-norm", "--joints", "j2", "--times", "1",
                                                                    "--out", str(t / "c"), *o])[1],
            out="c", expect="error")
    add("campaign noisy --seeds 2 (valid)", lambda t: (_files(t), ["campaign", str(t / "noisy.toml"), "--strategies",
                                                                  "min-norm", "--joints", "j2", "--times", "1",
                                                                  "--seeds", "2", "--out", str(t / "c")])[1],
        out="c", expect="ok")
    for o in (["--strategies", "nope"], ["--strategies", ""], ["--workers", "0"], ["--workers", "x"]):
        add(f"compare {' '.join(o)!r}", lambda t, o=o: (_files(t), ["compare", str(t / "plain.toml"), "--no-log",
                                                                   "--out", str(t / "o"), *o])[1], expect="error")
    for argv in ([], ["nope"], ["--version"], ["run", "--help"], ["analyze", "--help"], ["figures", "--help"],
                 ["model"], ["model", "from-dh"], ["model", "from-dh", "--help"], ["schema"], ["run", "nope-scenario"],
                 ["run", "x\ny.toml"], ["campaign"], ["compare"]):
        add(f"argv {argv!r}", lambda t, a=argv: list(a))
    return [Attack("command lines", name, _argv_attack(argv, **kw)) for name, argv, kw in A]


# ---------------------------------------------------------------------------- determinism and numerics
def _drop_timing(s: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in s.items() if k not in ("wall_time", "realtime_factor")}


def _same_run_twice(extra: str, initial: str = "") -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        sc = tmp / "d.toml"
        text = BASE.format(model=PLANAR3R.as_posix()) + extra
        sc.write_text(_set_key(text, "initial", "noise", initial) if initial else text)
        got = []
        for i in range(2):
            o = cli(["run", str(sc), "--no-log", "--json", "--out", str(tmp / f"o{i}")])
            why = judge(o, json_out=True, expect="ok")
            if why:
                return why
            got.append(_drop_timing(strict_json(o.out)))
        return None if got[0] == got[1] else "two runs of one scenario differ"

    return go


def _same_cells_twice(extra: str, joints: tuple[str, ...]) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        from ftcontrol.experiments.campaign.execution import run_cell
        from ftcontrol.experiments.campaign.plan import Cell

        sc = tmp / "d.toml"
        sc.write_text(BASE.format(model=PLANAR3R.as_posix()).split("[[failures]]")[0] + extra)
        cell = Cell.make("relative-maximin", joints, 0.1, 3, mode="free" if "free" in extra else "locked")
        a, b = (run_cell(str(sc), cell) for _ in range(2))
        if a["error"]:
            return f"cell raised: {a['error']}"
        return None if {k: repr(v) for k, v in _drop_timing(a).items()} == {k: repr(v) for k, v in _drop_timing(b).items()} \
            else "one cell run twice gave different rows"

    return go


def _campaign_twice(tmp: Path) -> str | None:
    _files(tmp)
    rows = []
    for i in range(2):
        out = tmp / f"c{i}"
        o = cli(["campaign", str(tmp / "noisy.toml"), "--strategies", "min-norm,relative-maximin", "--joints", "j1,j3",
                 "--times", "1", "--seeds", "2", "--out", str(out)])
        why = judge(o, out_dir=out)
        if why:
            return why
        rows.append([{k: v for k, v in r.items() if k not in ("wall_time", "realtime_factor", "checksum")}
                     for r in csv.DictReader((out / "results.csv").open())])
    if rows[0] != rows[1]:
        return "one campaign run twice gave different rows"
    by_seed = {r["seed"]: r["pre_max_position"] for r in rows[0] if r["strategy"] == "min-norm" and not r["failed_joints"]}
    return None if len(set(by_seed.values())) == 2 else f"seeds 0 and 1 gave the same run: {by_seed}"


def _diverging(command: str, failure: bool) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        from conftest import write_unstable_scenario

        sc = write_unstable_scenario(tmp, failure_time=0.5 if failure else None)
        out = tmp / "out"
        argv = {"run": ["run", str(sc), "--out", str(out)],
                "compare": ["compare", str(sc), "--strategies", "min-norm,relative-maximin", "--no-log", "--out", str(out)],
                "campaign": ["campaign", str(sc), "--strategies", "min-norm", "--joints", "j2", "--times", "0.5",
                             "--out", str(out)]}[command]
        o = cli(argv)
        why = judge(o, out_dir=out)
        if why:
            return why
        if command == "campaign":
            rows = list(csv.DictReader((out / "results.csv").open()))
            return None if rows and all(r["error"].startswith("diverged at t = ") for r in rows) else "diverged cells not marked"
        found = list(out.rglob("summary.json"))
        if o.code != 2 or not found or any(json.loads(p.read_text())["status"] != "diverged" for p in found[:1]):
            return f"a diverging run not reported diverged (exit {o.code})"
        return None

    return go


def _json_extreme(args: list[str], check: Callable[[dict[str, Any]], bool]) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        o = cli(args)
        why = judge(o, json_out=True)
        if why:
            return why
        return None if check(strict_json(o.out)) else "unexpected values"

    return go


def _run_extreme(key_table: tuple[str, str, str], expect_steps: int | None = None) -> Callable[[Path], str | None]:
    def go(tmp: Path) -> str | None:
        table, key, value = key_table
        sc = tmp / "x.toml"
        sc.write_text(_set_key(BASE.format(model=PLANAR3R.as_posix()), table, key, value))
        o = cli(["run", str(sc), "--no-log", "--json", "--out", str(tmp / "o")])
        why = judge(o, json_out=True, out_dir=tmp / "o")
        if why or expect_steps is None:
            return why
        if o.code != 0:
            return f"refused: {o.err.strip()[:200]}"
        steps = strict_json(o.out)["control_steps"]
        return None if steps == expect_steps else f"{steps} control steps, expected {expect_steps}"

    return go


def numeric_attacks() -> list[Attack]:
    import math as m

    try:
        from ftcontrol.io.analysis import MAX_FAILURE_SETS
    except ImportError:  # a version of the code without the limit (the attack then checks 50000)
        MAX_FAILURE_SETS = 50_000

    out: list[tuple[str, Callable[[Path], str | None]]] = [
        ("run twice: locked failure", _same_run_twice("")),
        ("run twice: free failure", _same_run_twice('mode = "free"\ndetection_delay = 0.05\n')),
        ("run twice: free never braked", _same_run_twice('mode = "free"\nbrake_on_detection = false\n')),
        ("run twice: start noise", _same_run_twice("", initial="0.02")),
        ("cell twice: locked", _same_cells_twice("", ("j1",))),
        ("cell twice: free", _same_cells_twice("", ("j2",))),
        ("cell twice: two joints", _same_cells_twice("", ("j1", "j3"))),
        ("campaign twice, seeds vary", _campaign_twice),
        ("diverging run", _diverging("run", False)),
        ("diverging run with a failure", _diverging("run", True)),
        ("diverging compare", _diverging("compare", False)),
        ("diverging campaign", _diverging("campaign", True)),
        ("analyze: w overflows", _json_extreme(["analyze", "--jacobian", _matrix(60, 61, None, 1).replace("e", "e"),
                                                "--json"], lambda r: all(x is None or m.isfinite(x) for x in r["r"]))),
        ("analyze: huge near-equal rows", _json_extreme(["analyze", "--jacobian", "1e6,1e6,1e6;1e6,1e6,0.999999e6", "--json",
                                                         "--failures", "2"], lambda r: r["w"] is None or r["w"] >= 0)),
        ("analyze: subnormal entries", _json_extreme(["analyze", "--jacobian", "1e-300,0,1e-300;0,1e-300,1e-300", "--json",
                                                      "--failures", "2"], lambda r: isinstance(r["rank"], int))),
        ("analyze: 60x61 near 1e6", _json_extreme(["analyze", "--jacobian", _matrix(60, 61, 9e5), "--json"],
                                                  lambda r: isinstance(r["events"], list))),
        ("analyze: K-sets at the limit", _json_extreme(
            ["analyze", "--jacobian", _matrix(9, 18), "--failures", "6", "--json"],
            lambda r: len(r["sets"]) == m.comb(18, 6) <= MAX_FAILURE_SETS)),
        ("9 control steps refused", _run_extreme(("path", "duration", "0.09"))),
        ("10 control steps accepted", _run_extreme(("path", "duration", "0.1"), 20)),
        ("tolerance 0", _run_extreme(("path", "tolerance", "0.0"))),
        ("rate 10 kHz", _run_extreme(("controller", "rate", "10000.0"))),
        ("scale 1e-3", _run_extreme(("model", "scale", "1e-3"))),
        ("scale 1e3", _run_extreme(("model", "scale", "1e3"))),
        ("gain 1e300", _run_extreme(("controller", "position_gain", "1e300"))),
        ("velocity limit 1e-6", _run_extreme(("controller", "velocity_limits", "1e-6"))),
    ]
    return [Attack("determinism and numerics", n, f) for n, f in out]


# ---------------------------------------------------------------------------- main
def run_attacks(attacks: list[Attack], *, verbose: bool) -> list[Verdict]:
    verdicts: list[Verdict] = []
    t0 = time.perf_counter()
    for i, a in enumerate(attacks):
        with tempfile.TemporaryDirectory() as d:
            cwd = os.getcwd()
            os.chdir(d)
            try:
                why = a.run(Path(d))
            except Exception as exc:  # noqa: BLE001 - the harness's own failure counts as a break
                why = f"harness: {type(exc).__name__}: {exc}"
            finally:
                if Path("MUJOCO_LOG.TXT").exists():
                    why = why or "MUJOCO_LOG.TXT written"
                os.chdir(cwd)
        verdicts.append(Verdict(a.category, a.name, why is None, why or ""))
        if verbose or why:
            print(f"[{i + 1}/{len(attacks)} {time.perf_counter() - t0:.0f}s] {'held ' if why is None else 'BROKE'} "
                  f"{a.category}: {a.name!r}" + (f": {why}" if why else ""), flush=True)
    return verdicts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=CATEGORIES)
    ap.add_argument("--json", type=Path, help="write every verdict here")
    ap.add_argument("-v", "--verbose", action="store_true")
    a = ap.parse_args()
    attacks = [*scenario_attacks(), *command_attacks(), *numeric_attacks()]
    if a.only:
        attacks = [x for x in attacks if x.category == a.only]
    verdicts = run_attacks(attacks, verbose=a.verbose)
    tried = Counter(v.category for v in verdicts)
    held = Counter(v.category for v in verdicts if v.held)
    print("\n| category | tried | held | broke |\n|---|---|---|---|")
    for c in CATEGORIES:
        if tried[c]:
            print(f"| {c} | {tried[c]} | {held[c]} | {tried[c] - held[c]} |")
    if a.json:
        a.json.write_text(json.dumps([v.__dict__ for v in verdicts], indent=1))
    return 0 if all(v.held for v in verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
