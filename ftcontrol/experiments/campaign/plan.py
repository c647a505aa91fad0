"""Campaign planning: the grid of cells and the validated :class:`CampaignPlan`.

See :mod:`ftcontrol.experiments.campaign` for the grid, the cell ids and the time rule.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypedDict

from ftcontrol.errors import InputError
from ftcontrol.sim.scenario import Scenario, load_scenario

__all__ = ["FREE_DETECTION_DELAY", "MAX_CELLS", "MAX_DETECTION_DELAY", "MAX_SEED", "MAX_SEEDS", "MAX_TASKS", "MAX_TIMES",
           "MAX_WORKERS", "MODES", "STARTS", "CampaignPlan", "Cell", "detection_delays", "parse_modes", "parse_starts",
           "parse_times", "plan_cells", "resolve_campaign"]

MAX_WORKERS = 256
"""Largest ``--workers`` (worker processes)."""
MAX_TIMES = 1000
"""Largest number of failure times (``--times N`` or a list)."""
MAX_SEED = 2**32 - 1
"""Seeds are in ``0 .. MAX_SEED`` (numpy's seed range); ``--seed + --seeds - 1`` too."""
MAX_SEEDS = 1000
"""Largest ``--seeds``."""
MAX_CELLS = 1_000_000
"""Largest campaign grid."""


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
        task: index of the task variant (``--tasks``), -1 for the scenario's own task.
        start: ``scenario`` (the scenario's ``[initial]``), ``local`` or ``global``
            (``mode = "optimize"`` from it with that ``optimize_search``).
        tasks, task_seed: how many task variants were drawn, and from which seed.
        mode: failure mode of every failed joint, ``locked`` or ``free`` (see :data:`MODES`).
        detection_delay: seconds from the failure to the controller learning of it (for a
            free failure: how long the joint swings before its brake engages).
        limits: the limits added to the scenario's ``[[limits]]`` (the command line's
            ``--limit``), as a JSON list of declarations; empty for none. Not in the id.
    """

    cell_id: str
    strategy: str
    joints: tuple[str, ...]
    time: float | None
    seed: int
    task: int = -1
    start: str = "scenario"
    tasks: int = 0
    task_seed: int = 0
    mode: str = "locked"
    detection_delay: float = 0.0
    limits: str = ""

    @staticmethod
    def make(strategy: str, joints: Sequence[str], time_s: float | None, seed: int, *, task: int = -1,
             start: str = "scenario", tasks: int = 0, task_seed: int = 0, mode: str = "locked",
             detection_delay: float = 0.0) -> Cell:
        """A cell with its id computed from the coordinates (``task``: index of a drawn task
        variant, -1 for the scenario's own task, of ``tasks`` drawn from ``task_seed``;
        ``start``: ``scenario``, ``local`` or ``global``, see :data:`STARTS`; ``mode``:
        ``locked`` or ``free``, the id gains ``|mode=free`` only for free so that
        locked-only campaigns keep their ids)."""
        j = "+".join(joints) if joints else "none"
        t = "none" if time_s is None else f"{time_s:.3f}"
        cid = f"{strategy}|{j}|t={t}|s={seed}"
        if task >= 0:
            cid += f"|task={task}"
        if start != "scenario":
            cid += f"|start={start}"
        if mode != "locked":
            cid += f"|mode={mode}"
        return Cell(cid, strategy, tuple(joints), time_s, int(seed), int(task), start, int(tasks), int(task_seed),
                    mode, float(detection_delay))

    def failures(self) -> list[dict[str, Any]]:
        """The ``failures`` override for the scenario (a free failure brakes on detection)."""
        if self.time is None:
            return []
        return [{"joint": j, "time": float(self.time), "mode": self.mode, "detection_delay": float(self.detection_delay)}
                for j in self.joints]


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
        if not 1 <= n <= MAX_TIMES:
            raise InputError(f"the number of failure times must be in 1..{MAX_TIMES}, got {n}", field=field)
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
    if len(out) > MAX_TIMES:
        raise InputError(f"at most {MAX_TIMES} failure times, got {len(out)}", field=field)
    if len({f"{t:.3f}" for t in out}) != len(out):
        raise InputError(f"repeated failure time (times are compared to the millisecond): {s}", field=field)
    return out


class _TaskCoords(TypedDict):
    """The task coordinates :func:`plan_cells` passes to every :meth:`Cell.make` of a row."""

    task: int
    start: str
    tasks: int
    task_seed: int


def plan_cells(
    scenario: Scenario,
    strategies: Sequence[str],
    joints: Sequence[str],
    times: Sequence[float],
    failures: int,
    seeds: int,
    base_seed: int,
    *,
    tasks: int = 0,
    starts: Sequence[str] = ("scenario",),
    modes: Sequence[str] = ("locked",),
    delays: dict[str, float] | None = None,
) -> list[Cell]:
    """The campaign grid, sorted by cell id (see the module docstring): strategies x failure
    sets x times x seeds x failure modes, plus a no-failure cell per strategy and seed (a
    no-failure cell has no mode: it is shared by the modes), for each start and each of
    ``tasks`` task variants (the scenario's own task when 0). ``delays``: the detection
    delay (s) of each mode (default 0).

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
    for task, start, k, s in itertools.product(range(tasks) if tasks else [-1], starts, range(seeds), strategies):
        kw: _TaskCoords = {"task": task, "start": start, "tasks": tasks, "task_seed": base_seed}
        cells.append(Cell.make(s, (), None, base_seed + k, **kw))
        for mode, js, t in itertools.product(modes, sets, times):
            cells.append(Cell.make(s, js, float(t), base_seed + k, **kw, mode=mode,
                                   detection_delay=float((delays or {}).get(mode, 0.0))))
    if len(cells) > MAX_CELLS:
        raise InputError(f"{len(cells)} cells: more than {MAX_CELLS}", field="campaign")
    ids = [c.cell_id for c in cells]
    if len(set(ids)) != len(ids):
        raise InputError("two cells have the same id (failure times closer than 1 ms)", field="--times")
    return sorted(cells)


STARTS: tuple[str, ...] = ("scenario", "local", "global")
"""Start configurations a campaign can compare: the scenario's ``[initial]`` as it is, or
``mode = "optimize"`` from it with ``optimize_search = "local"`` / ``"global"``."""

MAX_TASKS = 1000
"""Most task variants of one campaign."""

MODES: tuple[str, ...] = ("locked", "free")
"""Failure modes a campaign can compare (``[[failures]] mode``): ``locked`` (the brake holds
the joint at once) and ``free`` (the actuator gives no torque; the joint swings until the
failure is detected, ``--detection-delay`` later, and its brake engages there)."""

FREE_DETECTION_DELAY = 0.2
"""Default detection delay (s) of the free cells: long enough for a joint to swing visibly
(on the iiwa campaign circle the shoulder j2, failing at 2 s, falls 0.25 rad in 0.2 s),
short against the paths (seconds)."""

MAX_DETECTION_DELAY = 3600.0
"""Largest ``--detection-delay`` (s), as in ``[[failures]] detection_delay``."""


def _parse_choices(value: str | Sequence[str], choices: Sequence[str], field: str) -> list[str]:
    """A comma list (or sequence) of distinct names among ``choices``, for option ``field``."""
    items = [x.strip() for x in value.split(",")] if isinstance(value, str) else list(value)
    items = [x for x in items if x]
    if not items or any(x not in choices for x in items) or len(set(items)) != len(items):
        raise InputError(f"give distinct names among {', '.join(choices)}, got {value!r}", field=field)
    return items


def parse_modes(modes: str | Sequence[str]) -> list[str]:
    """``--modes``: a comma list of :data:`MODES`."""
    return _parse_choices(modes, MODES, "--modes")


def detection_delays(modes: Sequence[str], delay: float | None) -> dict[str, float]:
    """The detection delay (s) of each mode: ``delay`` for every mode when given, else 0 for
    ``locked`` and :data:`FREE_DETECTION_DELAY` for ``free``.

    Raises:
        InputError: ``delay`` not a finite number in ``[0, MAX_DETECTION_DELAY]``.
    """
    if delay is not None:
        if not (isinstance(delay, (int, float)) and math.isfinite(delay) and 0.0 <= delay <= MAX_DETECTION_DELAY):
            raise InputError(f"must be a number of seconds in [0, {MAX_DETECTION_DELAY:g}], got {delay!r}",
                             field="--detection-delay")
        return {m: float(delay) for m in modes}
    return {m: (FREE_DETECTION_DELAY if m == "free" else 0.0) for m in modes}


def parse_starts(starts: str | Sequence[str]) -> list[str]:
    """``--starts``: a comma list of :data:`STARTS`."""
    return _parse_choices(starts, STARTS, "--starts")


def _check_tasks(sc: Scenario, tasks: int, seed: int) -> None:
    """``--tasks`` in 0..MAX_TASKS, and that many reachable variants exist."""
    if not 0 <= tasks <= MAX_TASKS:
        raise InputError(f"must be in 0..{MAX_TASKS}, got {tasks}", field="--tasks")
    if tasks:
        from ftcontrol.experiments.campaign.tasks import draw_task_variants

        draw_task_variants(sc, tasks, seed)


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


def _parse_joints(joints: str | Sequence[str] | None, names: Sequence[str], failures: int) -> list[str]:
    """The failed-joint list of ``--joints`` (``"all"``, a comma list or a sequence), checked
    against the arm's joints."""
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
    return jl


def _check_failures(failures: int, n: int, m: int, source: str) -> None:
    """``failures`` is 1 or 2, and the arm has that many degrees of redundancy for 2."""
    if failures not in (1, 2):
        raise InputError(f"must be 1 or 2, got {failures}", field="--failures")
    if failures == 2 and n - m < 2:
        raise InputError(
            f"two simultaneous failures need two or more degrees of redundancy; this arm has {n - m} "
            f"({n} joints, {m}-D task)", source=source, field="--failures",
        )


def _check_seeds(seed: int, seeds: int) -> None:
    """``--seed`` in 0..MAX_SEED, ``--seeds`` in 1..MAX_SEEDS, the last seed in range too."""
    if not 0 <= seed <= MAX_SEED:
        raise InputError(f"must be in 0..{MAX_SEED}, got {seed}", field="--seed")
    if not 1 <= seeds <= MAX_SEEDS:
        raise InputError(f"must be in 1..{MAX_SEEDS}, got {seeds}", field="--seeds")
    if seed + seeds - 1 > MAX_SEED:
        raise InputError(f"the last seed {seed + seeds - 1} exceeds {MAX_SEED}", field="--seeds")


def _check_seeds_vary(sc: Scenario, seeds: int, tasks: int, starts: Sequence[str]) -> None:
    """``--seeds`` above 1 only when a seed changes a run. A cell's seed draws the start noise
    (``[initial].noise`` > 0; a task variant has none: it starts from its own drawn
    configuration) and the global start search's samples (``--starts global``, or the
    scenario's ``optimize_search = "global"``); with neither, every seed would repeat the same
    run and the "run-to-run spread" would be zero by construction."""
    if seeds <= 1:
        return
    init = sc.initial
    noisy = tasks == 0 and init.noise > 0
    own_global = init.resolved_mode == "optimize" and init.optimize_search == "global"
    if any(s == "global" or noisy or (s == "scenario" and own_global) for s in starts):
        return
    why = ("with --tasks each task variant starts from its own drawn configuration, without start noise" if tasks
           else "the scenario has no start noise ([initial].noise = 0)")
    fix = "use more --tasks for spread over starts, or add --starts global" if tasks else \
        "set [initial].noise (e.g. 0.02 rad) or add --starts global"
    raise InputError(f"{seeds} seeds would repeat the same runs: {why} and no start search is seeded; {fix}",
                     field="--seeds")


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
    tasks: int = 0,
    starts: str | Sequence[str] = "scenario",
    modes: str | Sequence[str] = "locked",
    detection_delay: float | None = None,
    compare: str | None = None,
    limits: Sequence[Mapping[str, Any]] = (),
) -> CampaignPlan:
    """Validate every input and build the plan; writes nothing.

    ``compare``: the pre-specified comparisons, ``"arm:reference,..."`` (arms as in the
    report, e.g. ``relative-maximin@global:relative-maximin``), recorded in ``campaign.json``
    as ``arguments.comparisons``; default: the design's family (each strategy against
    min-norm; :func:`~ftcontrol.experiments.campaign.family.design_family`). A bad
    ``compare`` raises :class:`~ftcontrol.errors.InputError` too. ``limits``: declarations
    added to the scenario's ``[[limits]]`` in every cell (``ftcontrol campaign --limit``,
    :mod:`ftcontrol.sim.limit_option`), recorded as ``arguments.limits``.

    Raises:
        InputError: unknown strategy/joint (valid names listed), an empty grid,
            ``failures=2`` on an arm with fewer than two degrees of redundancy, a strategy
            named explicitly that the arm cannot use, a bad scenario, ``seeds > 1`` where
            no seed changes a run (no start noise and no seeded global start search).
    """
    from ftcontrol.experiments.strategy_choice import parse_strategies, select_strategies
    from ftcontrol.sim.simulation import build_simulation

    p = Path(scenario_path)
    sc = load_scenario(p)
    digest = hashlib.sha256(p.read_bytes()).hexdigest()
    extra = [dict(d) for d in limits]
    if extra:
        sc = sc.with_overrides(limits=[*(d.declaration() for d in sc.limits), *extra])
    base = sc.with_overrides(failures=[])
    strat_list = parse_strategies(strategies if isinstance(strategies, str) or strategies is None else ",".join(strategies))
    kin = build_simulation(base).kinematics  # validates the scenario itself
    names = tuple(kin.joint_names)
    _check_failures(failures, kin.n, kin.m, str(p))
    jl = _parse_joints(joints, names, failures)
    tl = parse_times(times, sc.duration, sc.end_time) if isinstance(times, str) else [float(t) for t in times]
    _check_seeds(seed, seeds)
    strat_ok = select_strategies(strat_list, kin.n - kin.m, source=base.source, quiet=quiet)
    start_list = parse_starts(starts)
    if not 0 <= tasks <= MAX_TASKS:
        raise InputError(f"must be in 0..{MAX_TASKS}, got {tasks}", field="--tasks")
    _check_seeds_vary(sc, seeds, tasks, start_list)
    _check_tasks(base, tasks, seed)
    mode_list = parse_modes(modes)
    delays = detection_delays(mode_list, detection_delay)
    cells = plan_cells(sc, strat_ok, jl, tl, failures, seeds, seed, tasks=tasks, starts=start_list,
                       modes=mode_list, delays=delays)
    arguments: dict[str, Any] = {
        "strategies": strat_ok, "joints": jl, "times": [float(t) for t in tl], "failures": int(failures),
        "seed": int(seed), "seeds": int(seeds), "tasks": int(tasks), "starts": start_list,
    }
    if mode_list != ["locked"] or any(delays.values()):  # a locked-only campaign keeps its manifest
        arguments.update(modes=mode_list, detection_delays=delays)
    if compare is not None:  # a campaign without a declared family keeps its manifest
        from ftcontrol.experiments.campaign.family import design_arms, parse_comparisons

        arguments["comparisons"] = parse_comparisons(compare, design_arms(strat_ok, start_list, mode_list))
    if extra:  # a campaign without added limits keeps its manifest and cells
        arguments["limits"] = extra
        text = json.dumps(extra, sort_keys=True, separators=(",", ":"))
        cells = [replace(c, limits=text) for c in cells]
    out = Path(out_dir) if out_dir is not None else Path("runs") / f"campaign-{sc.display_name}"
    return CampaignPlan(p.resolve(), digest, sc, arguments, cells, names, out)
