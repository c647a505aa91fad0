"""Sensitivity of the main comparison to the evaluation and control settings.

The main comparison: relative-softmin and relative-maximin against min-norm on the iiwa
position campaign (``scenarios/campaign_iiwa.toml``), the family fixed by the design (each
against min-norm: 2 comparisons, Holm within them), at a reduced scale (``--tasks 12 --times
4`` by default: 12 task variants x 7 joints x 4 failure times = 336 paired failure cells per
comparison, 12 clusters, so the exact sign-flip test's smallest p is 2/4096). One factor is
changed at a time from the scenario's own value (the "base" row of every table; the base run
is shared by every table):

* ``tolerance``: ``[path].tolerance`` (m), which decides completion and recovery; it changes
  nothing in the physics, so its levels judge the base run's rows again (completed: the
  post-failure maximum position error within it; recovered, where judged: the post-recovery
  maximum within it; checked to reproduce the stored flags at the base tolerance) and
  evaluate them with the campaign's own :func:`campaign_evaluation` (position task only);
* ``recovery``: ``[path].recovery_window`` (s after each detection left out of recovery);
* ``delay``: the detection delay (s, ``campaign --detection-delay``);
* ``rate``: ``[controller].rate`` (Hz);
* ``gains``: ``[controller].position_gain`` (1/s) and ``[controller].gain`` (the secondary
  objective's gain ``k``: how hard the strategies climb their measure);
* ``mismatch``: ``[model_error]`` (the controller's model off in link lengths and masses by
  a relative std, :mod:`ftcontrol.sim.model_error`; one seeded draw per level).

Each level is one ``ftcontrol campaign`` of its own scenario file (written beside the runs,
the model by absolute path); the tables read its ``report.json``: per comparison and
endpoint (completion, recovery) the paired difference in points with its cluster-bootstrap
95 % interval and the Holm-adjusted cluster sign-flip p. A level whose ``report.json``
exists is not run again (delete it to redo). Usage::

    PYTHONPATH=. python benchmarks/sensitivity.py --out /tmp/sensitivity [--factors tolerance,delay]

writes ``<out>/<factor>.md`` (one table each, with the exact commands) and
``<out>/sensitivity.md`` (all of them).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "campaign_iiwa.toml"
REFERENCE = "min-norm"
ARMS = ("relative-softmin", "relative-maximin")

Level = tuple[str, dict[str, Any], list[str]]
"""(label, changes to the scenario's tables, extra campaign arguments)."""

FACTORS: dict[str, tuple[str, list[Level]]] = {
    "tolerance": ("[path].tolerance (m)", [  # evaluation only: the base run's rows judged again
        ("2 mm", {"rejudge": {"tolerance": 0.002}}, []),
        ("5 mm (base)", {}, []),
        ("10 mm", {"rejudge": {"tolerance": 0.010}}, []),
    ]),
    "recovery": ("[path].recovery_window (s)", [
        ("0.5 s (base)", {}, []),
        ("1.0 s", {"path": {"recovery_window": 1.0}}, []),
    ]),
    "delay": ("detection delay (s, --detection-delay)", [
        ("0 s (base)", {}, []),
        ("0.2 s", {}, ["--detection-delay", "0.2"]),
    ]),
    "rate": ("[controller].rate (Hz)", [
        ("50 Hz", {"controller": {"rate": 50.0}}, []),
        ("100 Hz (base)", {}, []),
    ]),
    "gains": ("[controller].position_gain K_p (1/s) and gain k (the secondary objective's, rad/s)", [
        ("K_p 10, k 5", {"controller": {"position_gain": 10.0}}, []),
        ("K_p 20, k 5 (base)", {}, []),
        ("K_p 20, k 2.5", {"controller": {"gain": 2.5}}, []),
    ]),
    "mismatch": ("[model_error] length and mass std (relative)", [
        ("none (base)", {}, []),
        ("2 % / 2 %", {"model_error": {"length": 0.02, "mass": 0.02, "seed": 0}}, []),
        ("5 % / 5 %", {"model_error": {"length": 0.05, "mass": 0.05, "seed": 0}}, []),
    ]),
}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def to_toml(data: dict[str, Any]) -> str:
    """A scenario mapping as TOML (scalars and arrays, tables, arrays of tables)."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict) and not
             (isinstance(v, list) and v and isinstance(v[0], dict))]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]", *(f"{k2} = {_value(v2)}" for k2, v2 in v.items())]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines += ["", f"[[{k}]]", *(f"{k2} = {_value(v2)}" for k2, v2 in item.items())]
    return "\n".join(lines) + "\n"


def level_scenario(base: Path, name: str, changes: dict[str, Any]) -> str:
    """The base scenario with ``changes`` merged into its tables, the model by absolute path."""
    data = tomllib.loads(base.read_text(encoding="utf-8"))
    data["name"] = name
    data["model"]["path"] = str((base.parent / data["model"]["path"]).resolve())
    for table, keys in changes.items():
        data.setdefault(table, {}).update(keys)
    return to_toml(data)


def _slug(factor: str, label: str) -> str:
    keep = "".join(c if c.isalnum() else "-" for c in label.replace("%", "pct").replace("/", "-"))
    return f"{factor}-" + "-".join(p for p in keep.split("-") if p)


def run_level(out: Path, factor: str, label: str, changes: dict[str, Any], extra: list[str],
              args: argparse.Namespace) -> tuple[Path, str]:
    """Run (or reuse) one level's campaign; returns its folder and the exact command."""
    slug = "base" if not changes and not extra else _slug(factor, label)  # one base run for every table
    scen = out / "scenarios" / f"{slug}.toml"
    scen.parent.mkdir(parents=True, exist_ok=True)
    scen.write_text(level_scenario(Path(args.scenario), slug, changes), encoding="utf-8")
    run_dir = out / "runs" / slug
    cmd = ["ftcontrol", "campaign", str(scen), "--strategies", ",".join((REFERENCE, *ARMS)), "--tasks", str(args.tasks),
           "--times", str(args.times), "--seed", str(args.seed), "--workers", str(args.workers), "--out", str(run_dir), *extra]
    if not (run_dir / "report.json").is_file():
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "ftcontrol.cli", *cmd[1:], "--force"], env=env, capture_output=True,
                              text=True)
        if proc.returncode != 0:
            raise SystemExit(f"{slug}: campaign failed (exit {proc.returncode}): {proc.stderr.strip()[-500:]}")
        print(f"{slug}: {time.perf_counter() - t0:.0f} s", flush=True)
    return run_dir, shlex.join(cmd)


def _pts(x: float) -> str:
    return f"{100 * x:+.1f}"


def _cell(pair: dict[str, Any]) -> str:
    e = pair["effect"]
    lo, hi = e["ci95"]
    return f"{_pts(e['difference'])} [{_pts(lo)}, {_pts(hi)}], p {pair['cluster_p_holm']:.2g}"


def level_rows(label: str, report: dict[str, Any]) -> list[str]:
    """Two table rows (completion, recovery) of one level."""
    pairs = {(p["a"], p["b"]): p for p in report["pairs"]}
    ref = report["strategies"][REFERENCE]
    rows = []
    for endpoint, rate in (("completion", "completion_rate"), ("recovery", "recovery_rate")):
        cells = [f"{100 * ref[rate]:.1f} %"]
        for arm in ARMS:
            p = pairs[(arm, REFERENCE)]
            cells.append(_cell(p if endpoint == "completion" else p["recovery"]))
        rows.append(f"| {label if endpoint == 'completion' else ''} | {endpoint} | " + " | ".join(cells) + " |")
    return rows


def rejudged_report(base_run: Path, tolerance: float) -> dict[str, Any]:
    """``report.json`` of the base run's rows judged at another position ``tolerance`` (m)."""
    import csv

    from ftcontrol.experiments.campaign.evaluation import campaign_evaluation
    from ftcontrol.experiments.campaign.report import campaign_family

    with open(base_run / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    man = json.loads((base_run / "campaign.json").read_text(encoding="utf-8"))
    out = []
    for r in rows:
        r = dict(r)
        if r.get("post_max_orientation"):
            raise SystemExit("the tolerance levels re-judge position tasks only")
        if r["failed_joints"] and not r.get("error"):
            base_tol = float(r["tolerance"])
            done = float(r["post_max_position"]) <= base_tol
            if (r["task_completed"] == "true") != done:  # the stored flag is what this rule gives
                raise SystemExit(f"cell {r['cell_id']}: task_completed is not post_max_position <= tolerance")
            r["task_completed"] = "true" if float(r["post_max_position"]) <= tolerance else "false"
            if r["task_recovered"] in ("true", "false") and r.get("post_recovery_max_position"):
                if (r["task_recovered"] == "true") != (float(r["post_recovery_max_position"]) <= base_tol):
                    raise SystemExit(f"cell {r['cell_id']}: task_recovered is not post_recovery_max <= tolerance")
                r["task_recovered"] = "true" if float(r["post_recovery_max_position"]) <= tolerance else "false"
            r["tolerance"] = repr(tolerance)
        out.append(r)
    return campaign_evaluation(out, family=campaign_family(man["arguments"], out))


def factor_table(factor: str, out: Path, args: argparse.Namespace) -> str:
    title, levels = FACTORS[factor]
    head = [f"#### Sensitivity to {title}", "",
            f"| level | endpoint | {REFERENCE} | " + " | ".join(f"{a} - {REFERENCE} (points, 95 % CI, Holm p)" for a in ARMS) + " |",
            "|---|---|---|" + "---|" * len(ARMS)]
    cmds, rows = [], []
    clusters = None
    for label, changes, extra in levels:
        if "rejudge" in changes:
            run_dir, cmd = run_level(out, factor, label, {}, [], args)
            report = rejudged_report(run_dir, changes["rejudge"]["tolerance"])
            cmd = f"# {label}: the base run's rows judged at {changes['rejudge']['tolerance']} m (rejudged_report)"
        else:
            run_dir, cmd = run_level(out, factor, label, changes, extra, args)
            report = json.loads((run_dir / "report.json").read_text(encoding="utf-8"))
        rows += level_rows(label, report)
        pair = report["pairs"][0]
        clusters = pair["cluster_test"]["clusters"]
        cmds.append(cmd)
    note = (f"Each level: {args.tasks} task variants x {args.times} failure times x every joint; clusters: {clusters} "
            f"task variants; family: {len(ARMS)} comparisons against {REFERENCE} (Holm within it); the interval is the "
            "cluster bootstrap's. Commands (scenario files written by `benchmarks/sensitivity.py`):")
    block = ["```bash", "# doc-test: skip (each campaign takes 1-3 min)", *cmds, "```"]
    return "\n".join([*head, *rows, "", note, "", *block]) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="folder for the scenario files, the campaigns and the tables")
    ap.add_argument("--scenario", default=str(BASE), help="the base campaign scenario (default: campaign_iiwa.toml)")
    ap.add_argument("--factors", default=",".join(FACTORS), help=f"comma list of {', '.join(FACTORS)}")
    ap.add_argument("--tasks", type=int, default=12)
    ap.add_argument("--times", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    factors = [f.strip() for f in args.factors.split(",") if f.strip()]
    bad = [f for f in factors if f not in FACTORS]
    if bad:
        ap.error(f"unknown factor(s) {', '.join(bad)}; valid: {', '.join(FACTORS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    tables = []
    for f in factors:
        text = factor_table(f, args.out, args)
        (args.out / f"{f}.md").write_text(text, encoding="utf-8")
        tables.append(text)
        print(text, flush=True)
    cmd = shlex.join(["python", "benchmarks/sensitivity.py", *(argv if argv is not None else sys.argv[1:])])
    (args.out / "sensitivity.md").write_text(f"Command: `PYTHONPATH=. {cmd}`\n\n" + "\n".join(tables), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
