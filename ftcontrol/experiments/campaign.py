"""``ftcontrol campaign``: failure-injection campaigns over strategies x joints x times.

The grid (:func:`plan_cells`)
    every strategy x every failed joint (``--failures 1``) or unordered joint pair
    (``--failures 2``) x every failure time x every seed, plus one no-failure cell per
    strategy and seed. ``--times N`` (an integer literal) means the N times
    ``duration * (k + 0.5) / N``, k = 0..N-1, i.e. the midpoints of N equal slices of the
    path (strictly inside it); ``--times 1.5,3`` (anything with a '.' or a ',') is an
    explicit list of seconds, each within ``[0, end_time)`` (write ``3.0`` for the single
    time 3 s). With ``--failures 2`` both joints of a pair lock at the same instant, with
    no detection delay. Cell ``seed`` = ``--seed`` + seed index; it replaces the
    scenario's ``seed``, which seeds the ``[initial] noise`` perturbation of the start.

Cell ids
    ``<strategy>|<joints or 'none'>|t=<time, 3 decimals, or 'none'>|s=<seed>``; stable
    across runs and used as the sort key of every report.

Output folder (default ``runs/campaign-<scenario name>``)
    ``campaign.json``  scenario path, SHA-256 of its bytes, the resolved arguments
    (strategies, joints, times, failures, seed, seeds) and the cell count. ``--workers``,
    ``--backend`` and ``--address`` are not part of it: they do not change the results.
    ``results.csv``    one row per finished cell, appended (and flushed) as cells finish:
    :data:`CELL_COLUMNS` then :data:`METRIC_COLUMNS` (the run summary's scalars,
    flattened: ``tracking.pre_failure.rms_position`` -> ``pre_rms_position``...; metres,
    radians, seconds as in :mod:`ftcontrol.io.summary`), then ``error`` (empty unless the
    cell's simulation raised). Columns :data:`TIMING_COLUMNS` depend on the machine;
    all others are identical whatever the number of workers or the backend.
    ``report.md`` and ``heatmap_<strategy>.png`` (:func:`write_report`).

Without ``--resume`` an existing ``results.csv`` / ``campaign.json`` is never
overwritten; ``--resume`` checks that the scenario bytes and the arguments are the same
and runs only the missing cells.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import statistics
import sys
from collections import defaultdict
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ftcontrol.errors import InputError
from ftcontrol.io.summary import csv_value
from ftcontrol.sim.scenario import Scenario, load_scenario

__all__ = [
    "CELL_COLUMNS",
    "METRIC_COLUMNS",
    "TIMING_COLUMNS",
    "Cell",
    "CampaignPlan",
    "flatten_summary",
    "parse_times",
    "plan_cells",
    "read_results",
    "run_campaign",
    "run_campaign_cli",
    "run_cell",
    "sign_test_p",
    "write_report",
]

CAMPAIGN_FORMAT = "ftcontrol.campaign/1"

CELL_COLUMNS: tuple[str, ...] = ("cell_id", "strategy", "failed_joints", "failure_time", "seed")
"""Cell coordinates in ``results.csv`` (``failed_joints`` is ``"j1"`` or ``"j1+j3"``, empty
for the no-failure cell; ``failure_time`` in s, empty for the no-failure cell)."""

METRIC_COLUMNS: tuple[str, ...] = (
    "task_completed",
    "pre_rms_position", "pre_max_position", "pre_rms_orientation", "pre_max_orientation",
    "post_rms_position", "post_max_position", "post_rms_orientation", "post_max_orientation",
    "min_r_pre_failure", "min_r_at_failure", "failed_joint_r_at_failure", "failed_joint_w_at_failure",
    "final_min_r", "final_w", "locked_drift_max",
    "slack_solves", "joint_limit_steps", "control_steps",
    "tolerance", "orientation_tolerance", "scale",
    "sim_time", "wall_time", "realtime_factor", "complete",
)
"""The run summary's scalar metrics, flattened (see :func:`flatten_summary`)."""

TIMING_COLUMNS: tuple[str, ...] = ("wall_time", "realtime_factor")
"""Columns that depend on the machine's speed (excluded from reproducibility checks)."""

ALL_COLUMNS: tuple[str, ...] = (*CELL_COLUMNS, *METRIC_COLUMNS, "error")


# ---------------------------------------------------------------------------- cells
@dataclass(frozen=True, order=True)
class Cell:
    """One campaign run.

    Attributes:
        cell_id: stable id built from the coordinates (the sort key).
        strategy: redundancy-resolution strategy.
        joints: failed joints (empty: the no-failure cell); all lock at ``time``.
        time: failure time (s), ``None`` for the no-failure cell.
        seed: the scenario seed of this run (base seed + seed index).
    """

    cell_id: str
    strategy: str
    joints: tuple[str, ...]
    time: float | None
    seed: int

    @staticmethod
    def make(strategy: str, joints: Sequence[str], time_s: float | None, seed: int) -> Cell:
        """A cell with its id computed from the coordinates."""
        j = "+".join(joints) if joints else "none"
        t = "none" if time_s is None else f"{time_s:.3f}"
        return Cell(f"{strategy}|{j}|t={t}|s={seed}", strategy, tuple(joints), time_s, int(seed))

    def failures(self) -> list[dict[str, Any]]:
        """The ``failures`` override for the scenario."""
        if self.time is None:
            return []
        return [{"joint": j, "time": float(self.time), "mode": "locked", "detection_delay": 0.0} for j in self.joints]


def parse_times(text: str, duration: float, end_time: float, *, field: str = "--times") -> list[float]:
    """Failure times from ``--times`` (see the module docstring).

    Raises:
        InputError: not a positive integer or a list of seconds in ``[0, end_time)``.
    """
    s = str(text).strip()
    if not s:
        raise InputError("empty; give N (e.g. 5) or seconds t1,t2,...", field=field)
    if "," not in s and "." not in s:
        try:
            n = int(s)
        except ValueError:
            raise InputError(f"not an integer count or a list of seconds: {s!r}", field=field) from None
        if n < 1:
            raise InputError(f"the number of failure times must be >= 1, got {n} (empty grid)", field=field)
        return [duration * (k + 0.5) / n for k in range(n)]
    out: list[float] = []
    for tok in s.split(","):
        tok = tok.strip()
        if not tok:
            continue
        try:
            t = float(tok)
        except ValueError:
            raise InputError(f"not a number of seconds: {tok!r}", field=field) from None
        if not (math.isfinite(t) and 0.0 <= t < end_time):
            raise InputError(f"failure time {tok} s is outside the run [0, {end_time:g}) s", field=field)
        out.append(t)
    if not out:
        raise InputError("no failure time given (empty grid)", field=field)
    if len({f"{t:.3f}" for t in out}) != len(out):
        raise InputError(f"repeated failure time (times are compared to the millisecond): {s}", field=field)
    return out


def plan_cells(
    scenario: Scenario,
    strategies: Sequence[str],
    joints: Sequence[str],
    times: Sequence[float],
    failures: int,
    seeds: int,
    base_seed: int,
) -> list[Cell]:
    """The campaign grid, sorted by cell id (see the module docstring).

    ``scenario`` is only used for its timing (failure times must lie in
    ``[0, end_time)``); names are assumed validated (:func:`resolve_campaign`).

    Raises:
        InputError: an empty grid or a failure time outside the run.
    """
    if failures not in (1, 2):
        raise InputError(f"must be 1 or 2, got {failures}", field="--failures")
    if seeds < 1:
        raise InputError(f"must be >= 1, got {seeds} (empty grid)", field="--seeds")
    for t in times:
        if not 0.0 <= t < scenario.end_time:
            raise InputError(f"failure time {t} s is outside the run [0, {scenario.end_time:g}) s", field="--times")
    sets = [tuple(c) for c in itertools.combinations(list(joints), failures)]
    if not strategies or not sets or not times:
        raise InputError(
            f"empty grid: {len(strategies)} strategies x {len(sets)} failure sets x {len(times)} times", field="campaign"
        )
    cells: list[Cell] = []
    for k in range(seeds):
        seed = base_seed + k
        for s in strategies:
            cells.append(Cell.make(s, (), None, seed))
            for js in sets:
                for t in times:
                    cells.append(Cell.make(s, js, float(t), seed))
    ids = [c.cell_id for c in cells]
    if len(set(ids)) != len(ids):
        raise InputError("two cells have the same id (failure times closer than 1 ms)", field="--times")
    return sorted(cells)


# ---------------------------------------------------------------------------- one cell
def flatten_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The scalar metrics of a run summary as one flat mapping (keys :data:`METRIC_COLUMNS`).

    ``tracking.pre_failure.X`` becomes ``pre_X``, ``tracking.post_failure.X`` ``post_X``;
    the other scalars keep their names.
    """
    flat: dict[str, Any] = {}
    for phase, prefix in (("pre_failure", "pre_"), ("post_failure", "post_")):
        for k, v in (summary.get("tracking", {}).get(phase) or {}).items():
            flat[prefix + k] = v
    for k, v in summary.items():
        if k != "seed" and (v is None or isinstance(v, (bool, int, float))):
            flat[k] = v
    return {k: flat.get(k) for k in METRIC_COLUMNS}


_SCENARIO_CACHE: dict[str, Scenario] = {}


def _load_cached(path: str) -> Scenario:
    sc = _SCENARIO_CACHE.get(path)
    if sc is None:
        sc = load_scenario(path)
        _SCENARIO_CACHE[path] = sc
    return sc


def run_cell(scenario_path: str, cell: Cell) -> dict[str, Any]:
    """Run one cell (loading the scenario file in this process) and return its csv row.

    A simulation that raises leaves the metrics empty and the message in ``error``; a
    Ctrl-C propagates.
    """
    from ftcontrol.experiments.runner import run_scenario

    sc = _load_cached(scenario_path)
    row: dict[str, Any] = {
        "cell_id": cell.cell_id, "strategy": cell.strategy, "failed_joints": "+".join(cell.joints),
        "failure_time": cell.time, "seed": cell.seed,
    }
    try:
        scc = sc.with_overrides(failures=cell.failures(), seed=cell.seed)
        res = run_scenario(scc, strategy=cell.strategy, out_dir=None, log=False)
        row.update(flatten_summary(res.summary))
        row["error"] = ""
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a numerical failure of one cell must not stop the campaign
        row.update({k: None for k in METRIC_COLUMNS})
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    return row


def _run_cell_payload(payload: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """Picklable worker entry point: ``(scenario path, asdict(cell))``."""
    path, c = payload
    return run_cell(path, Cell(c["cell_id"], c["strategy"], tuple(c["joints"]), c["time"], c["seed"]))


# ---------------------------------------------------------------------------- csv


def read_results(path: Path) -> list[dict[str, str]]:
    """Rows of a ``results.csv`` (strings; a torn last line without newline is ignored)."""
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(text.splitlines()))
    return [r for r in rows if r.get("cell_id")]


def _num(s: str | None) -> float:
    if s is None or s == "":
        return math.nan
    return float(s)


def _bool(s: str | None) -> bool:
    return s == "true"


class _ResultsWriter:
    """Append rows to ``results.csv``; header written once, flushed after each row."""

    def __init__(self, path: Path) -> None:
        self.path = path
        fresh = not path.exists() or path.stat().st_size == 0
        if not fresh:
            text = path.read_bytes()
            if not text.endswith(b"\n"):  # a torn last row (killed mid-write): drop it
                with open(path, "r+b") as fh:
                    fh.truncate(text.rfind(b"\n") + 1)
        self.fh = open(path, "a", encoding="utf-8", newline="")
        self.w = csv.writer(self.fh, lineterminator="\n")
        if fresh:
            self.w.writerow(ALL_COLUMNS)
            self.fh.flush()

    def write(self, row: dict[str, Any]) -> None:
        self.w.writerow([csv_value(row.get(k)) for k in ALL_COLUMNS])
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


# ---------------------------------------------------------------------------- planning
@dataclass
class CampaignPlan:
    """A validated campaign: what to run and where.

    Attributes:
        scenario_path: absolute path of the scenario file.
        scenario_sha256: hash of its bytes.
        scenario: the loaded scenario.
        arguments: the resolved arguments recorded in ``campaign.json``.
        cells: the full grid (sorted by id).
        joint_names: the arm's joints.
        out_dir: output folder.
    """

    scenario_path: Path
    scenario_sha256: str
    scenario: Scenario
    arguments: dict[str, Any]
    cells: list[Cell]
    joint_names: tuple[str, ...]
    out_dir: Path

    def manifest(self) -> dict[str, Any]:
        """The ``campaign.json`` content."""
        return {
            "format": CAMPAIGN_FORMAT,
            "scenario": str(self.scenario_path),
            "scenario_name": self.scenario.display_name,
            "scenario_sha256": self.scenario_sha256,
            "arguments": self.arguments,
            "joints_of_arm": list(self.joint_names),
            "cells": len(self.cells),
            "time_rule": "N -> duration*(k+0.5)/N, k=0..N-1; pairs lock at the same time",
        }


def resolve_campaign(
    scenario_path: str | Path,
    *,
    strategies: str | Sequence[str] | None = "all",
    joints: str | Sequence[str] | None = "all",
    times: str | Sequence[float] = "5",
    failures: int = 1,
    seed: int = 0,
    seeds: int = 1,
    out_dir: str | Path | None = None,
    quiet: bool = False,
) -> CampaignPlan:
    """Validate every input and build the plan; writes nothing.

    Raises:
        InputError: unknown strategy/joint (valid names listed), an empty grid,
        ``failures=2`` on an arm with fewer than two degrees of redundancy, a strategy
        named explicitly that the arm cannot use, a bad scenario.
    """
    from ftcontrol.experiments.compare import parse_strategies, resolve_strategies
    from ftcontrol.sim.simulation import build_simulation

    p = Path(scenario_path)
    sc = load_scenario(p)
    raw = p.read_bytes()
    digest = hashlib.sha256(raw).hexdigest()
    base = sc.with_overrides(failures=[])
    if isinstance(strategies, str) or strategies is None:
        strat_list = parse_strategies(strategies)
    else:
        strat_list = parse_strategies(",".join(strategies))
    sim = build_simulation(base)
    kin = sim.kinematics
    names = tuple(kin.joint_names)
    if failures not in (1, 2):
        raise InputError(f"must be 1 or 2, got {failures}", field="--failures")
    if failures == 2 and kin.n - kin.m < 2:
        raise InputError(
            f"two simultaneous failures need two or more degrees of redundancy; this arm has {kin.n - kin.m} "
            f"({kin.n} joints, {kin.m}-D task)", source=str(p), field="--failures",
        )
    if isinstance(joints, str) or joints is None:
        jtxt = "all" if joints is None else joints
        jl = list(names) if jtxt.strip().lower() == "all" else [j.strip() for j in jtxt.split(",") if j.strip()]
    else:
        jl = list(joints)
    if not jl:
        raise InputError(f"empty joint list (empty grid); valid joints: {', '.join(names)}", field="--joints")
    for j in jl:
        if j not in names:
            raise InputError(f"unknown joint {j!r}; valid joints: {', '.join(names)}", field="--joints")
    if len(set(jl)) != len(jl):
        raise InputError(f"a joint is listed twice: {','.join(jl)}", field="--joints")
    if failures == 2 and len(jl) < 2:
        raise InputError("--failures 2 needs at least two joints (empty grid)", field="--joints")
    if isinstance(times, str):
        tl = parse_times(times, sc.duration, sc.end_time)
    else:
        tl = [float(t) for t in times]
    if seeds < 1:
        raise InputError(f"must be >= 1, got {seeds} (empty grid)", field="--seeds")
    strat_ok = resolve_strategies(base, strat_list, quiet=quiet)
    cells = plan_cells(sc, strat_ok, jl, tl, failures, seeds, seed)
    arguments = {
        "strategies": strat_ok, "joints": jl, "times": [float(t) for t in tl], "failures": int(failures),
        "seed": int(seed), "seeds": int(seeds),
    }
    out = Path(out_dir) if out_dir is not None else Path("runs") / f"campaign-{sc.display_name}"
    return CampaignPlan(p.resolve(), digest, sc, arguments, cells, names, out)


def _prepare_out_dir(plan: CampaignPlan, resume: bool) -> list[Cell]:
    """Check the output folder against the plan; return the cells still to run.

    Raises:
        InputError: existing results without ``resume``; on ``resume``, a missing
        ``campaign.json`` or one from another scenario / other arguments. Nothing is
        modified in these cases.
    """
    out = plan.out_dir
    man_path, res_path = out / "campaign.json", out / "results.csv"
    existing = man_path.exists() or (res_path.exists() and res_path.stat().st_size > 0)
    if not resume:
        if existing:
            raise InputError("already holds campaign results; use --resume or another --out", field=str(out))
        return list(plan.cells)
    if not man_path.exists():
        raise InputError("nothing to resume: no campaign.json (run without --resume)", field=str(out))
    try:
        man = json.loads(man_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"unreadable campaign.json ({exc})", field=str(out)) from None
    if man.get("scenario_sha256") != plan.scenario_sha256:
        raise InputError(
            f"cannot resume: the results are from another scenario (or it changed since): {man.get('scenario')}",
            field=str(out),
        )
    if man.get("arguments") != plan.arguments:
        old, new = man.get("arguments") or {}, plan.arguments
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        raise InputError(f"cannot resume with other arguments (differ: {', '.join(diff)})", field=str(out))
    done = {r["cell_id"] for r in read_results(res_path)} if res_path.exists() else set()
    return [c for c in plan.cells if c.cell_id not in done]


# ---------------------------------------------------------------------------- execution
def _progress() -> Any:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    class _Rate(TextColumn):
        def render(self, task: Any) -> Any:  # type: ignore[override]
            from rich.text import Text

            el = task.elapsed or 0.0
            return Text(f"{task.completed / el:.2f} cells/s" if el > 0 else "- cells/s")

    return Progress(TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(), _Rate(""), TimeElapsedColumn(),
                    TextColumn("eta"), TimeRemainingColumn(), transient=False)


def _execute_local(path: str, cells: list[Cell], workers: int, on_row: Callable[[dict[str, Any]], None]) -> None:
    if workers == 1:
        for c in cells:
            on_row(run_cell(path, c))
        return
    ctx = multiprocessing.get_context("spawn")
    # one BLAS thread per worker: the matrices are tiny and K workers already fill K cores
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        pending = {pool.submit(_run_cell_payload, (path, asdict(c))) for c in cells}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                on_row(f.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _execute_ray(path: str, cells: list[Cell], workers: int, address: str | None,
                 on_row: Callable[[dict[str, Any]], None]) -> None:
    try:
        import ray
    except ImportError:
        raise InputError("install the ray extra: pip install 'ftcontrol[ray]'", field="--backend ray") from None
    root = str(Path(__file__).resolve().parents[2])
    pp = os.pathsep.join([root, *([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])])
    runtime_env = {"env_vars": {"PYTHONPATH": pp}}
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, runtime_env=runtime_env, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(_run_cell_payload)
        pending = [remote.remote((path, asdict(c))) for c in cells]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_row(ray.get(ref))
    except BaseException:
        for ref in locals().get("pending", []):
            try:
                ray.cancel(ref)
            except Exception:
                pass
        raise
    finally:
        if started:
            ray.shutdown()


def run_campaign(
    plan: CampaignPlan,
    *,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    show: bool = True,
) -> Path:
    """Run the plan's missing cells, appending to ``results.csv``, then write the report.

    Returns:
        ``results.csv``'s path.

    Raises:
        InputError: see :func:`_prepare_out_dir`; ``backend="ray"`` without Ray installed.
    """
    if workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    if backend not in ("local", "ray"):
        raise InputError(f"unknown backend {backend!r}; valid: local, ray", field="--backend")
    todo = _prepare_out_dir(plan, resume)
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise InputError("install the ray extra: pip install 'ftcontrol[ray]'", field="--backend ray") from None
    out = plan.out_dir
    out.mkdir(parents=True, exist_ok=True)
    from ftcontrol.io.summary import write_json_atomic

    man_path = out / "campaign.json"
    if not man_path.exists():
        write_json_atomic(man_path, plan.manifest())
    writer = _ResultsWriter(out / "results.csv")
    total = len(plan.cells)
    if show:
        print(f"{plan.scenario.display_name}: {total} cells ({total - len(todo)} already done), "
              f"{workers} worker(s), backend {backend}; results in {out / 'results.csv'}")
    try:
        with _progress() as bar:
            if not show:
                bar.disable = True
            tid = bar.add_task("", total=total, completed=total - len(todo))

            def on_row(row: dict[str, Any]) -> None:
                writer.write(row)
                bar.advance(tid)
                if row.get("error"):
                    bar.console.print(f"[red]cell {row['cell_id']} failed:[/red] {row['error']}")

            if todo:
                if backend == "ray":
                    _execute_ray(str(plan.scenario_path), todo, workers, address, on_row)
                else:
                    _execute_local(str(plan.scenario_path), todo, workers, on_row)
    finally:
        writer.close()
    write_report(out, show=show)
    return out / "results.csv"


def run_campaign_cli(args: argparse.Namespace) -> int:
    """``ftcontrol campaign``; returns the exit code (130 after Ctrl-C, results kept)."""
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", field="--workers")
    plan = resolve_campaign(
        args.scenario, strategies=args.strategies, joints=args.joints, times=args.times, failures=args.failures,
        seed=args.seed, seeds=args.seeds, out_dir=args.out,
    )
    try:
        run_campaign(plan, workers=args.workers, backend=args.backend, address=args.address, resume=args.resume)
    except KeyboardInterrupt:
        print(f"ftcontrol: interrupted; finished cells are in {plan.out_dir / 'results.csv'} "
              f"(continue with the same command and --resume)", file=sys.stderr)
        return 130
    return 0


# ---------------------------------------------------------------------------- statistics
def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value for ``wins`` vs ``losses`` (ties dropped)."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _percentile(vals: Sequence[float], q: float) -> float:
    v = [x for x in vals if math.isfinite(x)]
    return float(np.percentile(v, q)) if v else math.nan


@dataclass
class _StrategyStats:
    strategy: str
    failure_cells: int
    completion_rate: float
    nominal_completion_rate: float
    median_post_max_mm: float
    p95_post_max_mm: float
    median_r: float
    worst_r: float
    worst_w: float
    median_min_r: float
    joint_limit_steps: int
    slack_solves: int
    errors: int


def _strategy_stats(strategy: str, rows: list[dict[str, str]]) -> _StrategyStats:
    fr = [r for r in rows if r["failed_joints"]]
    nf = [r for r in rows if not r["failed_joints"]]
    post = [_num(r["post_max_position"]) * 1e3 for r in fr]
    rs = [x for x in (_num(r["failed_joint_r_at_failure"]) for r in fr) if math.isfinite(x)]
    ws = [x for x in (_num(r["failed_joint_w_at_failure"]) for r in fr) if math.isfinite(x)]
    mins = [x for x in (_num(r.get("min_r_at_failure", "")) for r in fr) if math.isfinite(x)]
    return _StrategyStats(
        strategy=strategy,
        failure_cells=len(fr),
        completion_rate=sum(_bool(r["task_completed"]) for r in fr) / len(fr) if fr else math.nan,
        nominal_completion_rate=sum(_bool(r["task_completed"]) for r in nf) / len(nf) if nf else math.nan,
        median_post_max_mm=_percentile(post, 50),
        p95_post_max_mm=_percentile(post, 95),
        median_r=_percentile(rs, 50),
        worst_r=min(rs) if rs else math.nan,
        worst_w=min(ws) if ws else math.nan,
        median_min_r=_percentile(mins, 50),
        joint_limit_steps=int(sum(_num(r["joint_limit_steps"]) for r in rows if r["joint_limit_steps"])),
        slack_solves=int(sum(_num(r["slack_solves"]) for r in rows if r["slack_solves"])),
        errors=sum(1 for r in rows if r.get("error")),
    )


def _coord(r: dict[str, str]) -> tuple[str, str]:
    return (r["failed_joints"], f"{float(r['failure_time']):.3f}")


def _run_key(r: dict[str, str]) -> tuple[int, float]:
    """Sort key of a run: completed first, then smaller post-failure max error (inf if missing)."""
    e = _num(r["post_max_position"])
    return (0 if _bool(r["task_completed"]) else 1, e if math.isfinite(e) else math.inf)


def _compare_pair(a: str, b: str, by: dict[str, list[dict[str, str]]], seeds: int) -> str:
    """One sentence: is ``a``'s advantage over ``b`` larger than the run-to-run spread?"""
    ca: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    cb: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    for r in by[a]:
        if r["failed_joints"]:
            ca[_coord(r)].append(r)
    for r in by[b]:
        if r["failed_joints"]:
            cb[_coord(r)].append(r)
    common = sorted(set(ca) & set(cb))
    if not common:
        return f"**{a}** vs **{b}**: no common failure cells to compare."
    # paired comparison over cells (on each cell's seed-mean if several seeds)
    wins = losses = ties = 0
    for c in common:
        ka = (statistics.fmean(_run_key(r)[0] for r in ca[c]), statistics.fmean(_run_key(r)[1] for r in ca[c]))
        kb = (statistics.fmean(_run_key(r)[0] for r in cb[c]), statistics.fmean(_run_key(r)[1] for r in cb[c]))
        if ka[0] != kb[0]:
            wins, losses = (wins + 1, losses) if ka[0] < kb[0] else (wins, losses + 1)
        elif abs(ka[1] - kb[1]) <= 1e-9 or not (math.isfinite(ka[1]) and math.isfinite(kb[1])):
            ties += 1
        elif ka[1] < kb[1]:
            wins += 1
        else:
            losses += 1
    p = sign_test_p(wins, losses)
    paired = (f"{a} beats {b} in {wins} of {len(common)} failure cells ({losses} losses, {ties} ties; "
              f"better = completed, then smaller post-failure max error); sign test p = {p:.3g}")
    if seeds <= 1:
        verdict = "exceeds" if p < 0.05 else "does **not** exceed"
        return f"**{a}** vs **{b}**: {paired} -> the difference {verdict} the run-to-run spread (one seed, so judged by the paired sign test: significant if p < 0.05)."
    # several seeds: difference of means vs 2 standard errors from the seed-to-seed spread
    comp_a = [statistics.fmean(1.0 - _run_key(r)[0] for r in ca[c]) for c in common]
    comp_b = [statistics.fmean(1.0 - _run_key(r)[0] for r in cb[c]) for c in common]
    if statistics.fmean(comp_a) != statistics.fmean(comp_b):
        metric, fa, unit = "completion rate", (lambda r: 1.0 - _run_key(r)[0]), ""
    else:
        metric, fa, unit = "post-failure max error", (lambda r: _num(r["post_max_position"]) * 1e3), " mm"
    diffs, var = [], 0.0
    for c in common:
        xa = [fa(r) for r in ca[c]]
        xb = [fa(r) for r in cb[c]]
        diffs.append(statistics.fmean(xa) - statistics.fmean(xb))
        va = statistics.variance(xa) / len(xa) if len(xa) > 1 else 0.0
        vb = statistics.variance(xb) / len(xb) if len(xb) > 1 else 0.0
        var += va + vb
    d = statistics.fmean(diffs)
    se = math.sqrt(var) / len(common)
    exceeds = abs(d) > 2 * se
    verdict = "exceeds" if exceeds else "does **not** exceed"
    return (f"**{a}** vs **{b}**: mean {metric} difference {d:+.4g}{unit} (A - B) over {len(common)} cells x {seeds} seeds, "
            f"2 SE of the seed-to-seed spread = {2 * se:.3g}{unit} -> the difference {verdict} the run-to-run spread; "
            f"{paired}.")


def _fmt(x: float, digits: int = 3) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}g}" if abs(x) < 1e-3 else f"{x:.{digits}f}"


REPORT_HEADINGS: tuple[str, ...] = (
    "rank", "strategy", "failure cells", "completed after failure", "completed, no failure", "median post max err (mm)",
    "p95 post max err (mm)", "median r_i at failure", "worst r_i at failure", "worst w_i at failure",
    "median min r at failure", "joint-limit steps", "slack solves",
)


def _heatmap(path: Path, strategy: str, rows: list[dict[str, str]], joints_order: list[str], times: list[float]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = [r for r in rows if r["failed_joints"]]
    sets = sorted({r["failed_joints"] for r in fr}, key=lambda s: [joints_order.index(j) if j in joints_order else 99 for j in s.split("+")])
    tkeys = [f"{t:.3f}" for t in times]
    vals: dict[tuple[str, str], list[float]] = defaultdict(list)
    done: dict[tuple[str, str], list[bool]] = defaultdict(list)
    for r in fr:
        vals[_coord(r)].append(_num(r["post_max_position"]) * 1e3)
        done[_coord(r)].append(_bool(r["task_completed"]))
    M = np.full((len(sets), len(tkeys)), np.nan)
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            v = [x for x in vals.get((s, t), []) if math.isfinite(x)]
            if v:
                M[i, j] = float(np.mean(v))
    fig, ax = plt.subplots(figsize=(1.2 + 1.3 * max(len(tkeys), 2), 1.2 + 0.55 * max(len(sets), 2)))
    im = ax.imshow(M, aspect="auto", cmap="viridis", origin="upper")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label("post-failure max position error (mm)")
    finite = M[np.isfinite(M)]
    mid = float(np.nanmean(finite)) if finite.size else 0.0
    for i, s in enumerate(sets):
        for j, t in enumerate(tkeys):
            if np.isfinite(M[i, j]):
                ok = all(done.get((s, t), [False]))
                ax.text(j, i, f"{M[i, j]:.3g}" + ("" if ok else "*"), ha="center", va="center", fontsize=8,
                        color="white" if M[i, j] < mid else "black")
    ax.set_xticks(range(len(tkeys)), [f"{t:.2f}" for t in times])
    ax.set_yticks(range(len(sets)), sets)
    ax.set_xlabel("failure time (s)")
    ax.set_ylabel("failed joint(s)")
    ax.set_title(f"{strategy}: post-failure max position error (mm)\n(* = task not completed; mean over seeds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(out_dir: str | Path, *, show: bool = False) -> Path:
    """(Re)write ``report.md`` and ``heatmap_<strategy>.png`` from ``results.csv`` and
    ``campaign.json`` in ``out_dir``; print the per-strategy table if ``show``.

    Returns:
        ``report.md``'s path.
    """
    out = Path(out_dir)
    man = json.loads((out / "campaign.json").read_text(encoding="utf-8"))
    args = man["arguments"]
    rows = sorted(read_results(out / "results.csv"), key=lambda r: r["cell_id"])
    by: dict[str, list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        by[r["strategy"]].append(r)
    strategies = [s for s in args["strategies"] if s in by]
    stats = {s: _strategy_stats(s, by[s]) for s in strategies}

    def rank_key(s: str) -> tuple[float, float]:
        st = stats[s]
        cr = st.completion_rate if math.isfinite(st.completion_rate) else -1.0
        me = st.median_post_max_mm if math.isfinite(st.median_post_max_mm) else math.inf
        return (-cr, me)

    ranking = sorted(strategies, key=rank_key)
    table_rows = []
    for i, s in enumerate(ranking, 1):
        st = stats[s]
        table_rows.append([
            str(i), s, str(st.failure_cells), f"{100 * st.completion_rate:.1f}%" if math.isfinite(st.completion_rate) else "-",
            f"{100 * st.nominal_completion_rate:.0f}%" if math.isfinite(st.nominal_completion_rate) else "-",
            _fmt(st.median_post_max_mm), _fmt(st.p95_post_max_mm), _fmt(st.median_r, 4), _fmt(st.worst_r, 4),
            _fmt(st.worst_w, 4), _fmt(st.median_min_r, 4), str(st.joint_limit_steps), str(st.slack_solves),
        ])
    heat = []
    for s in strategies:
        heat.append(_heatmap(out / f"heatmap_{s}.png", s, by[s], list(man.get("joints_of_arm", args["joints"])), args["times"]))
    expected = man.get("cells")
    lines = [
        f"# Failure-injection campaign: {man.get('scenario_name', '')}",
        "",
        f"- scenario: `{man['scenario']}` (sha256 `{man['scenario_sha256'][:12]}...`)",
        f"- strategies: {', '.join(args['strategies'])}",
        f"- failed joints: {', '.join(args['joints'])}; {args['failures']} failure(s) per cell"
        + (" (both lock at the same time)" if args["failures"] == 2 else ""),
        f"- failure times (s): {', '.join(f'{t:.3f}' for t in args['times'])}",
        f"- seeds: {args['seeds']} (base seed {args['seed']})",
        f"- cells: {len(rows)} of {expected} finished" + ("" if len(rows) == expected else " (**incomplete campaign**)"),
        "",
        "## Per strategy",
        "",
        "Completion and errors over the cells with a failure; 'completed, no failure' is the "
        "no-failure cell(s); median / worst r_i and worst w_i: over failure cells, the failed joint's "
        "relative / reduced manipulability just before it locked; median min r at failure: the "
        "worst case over all working joints at that moment (what the maximin strategies raise); "
        "joint-limit steps and slack solves: totals over all cells.",
        "",
        "| " + " | ".join(REPORT_HEADINGS) + " |",
        "|" + "|".join("---" for _ in REPORT_HEADINGS) + "|",
        *["| " + " | ".join(r) + " |" for r in table_rows],
        "",
        "## Ranking",
        "",
        "By completion rate after a failure, then median post-failure max position error: "
        + " > ".join(f"**{s}**" for s in ranking) + ".",
        "",
    ]
    for a, b in zip(ranking, ranking[1:]):
        lines.append("- " + _compare_pair(a, b, by, int(args["seeds"])))
    errs = [r for r in rows if r.get("error")]
    if errs:
        lines += ["", "## Cells that raised", ""] + [f"- `{r['cell_id']}`: {r['error']}" for r in errs]
    lines += ["", "## Heat maps", ""] + [f"![{p.stem}]({p.name})" for p in heat]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if show:
        from rich.console import Console
        from rich.table import Table

        con = Console()
        if not con.is_terminal:
            con = Console(width=200)
        tab = Table(title=f"campaign {man.get('scenario_name', '')}: {len(rows)} cells")
        for h in REPORT_HEADINGS:
            tab.add_column(h, justify="left" if h == "strategy" else "right")
        for tr in table_rows:
            tab.add_row(*tr)
        con.print(tab)
        print(f"wrote {report} and {len(heat)} heat map(s) in {out}")
    return report
