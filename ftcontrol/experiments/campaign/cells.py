"""One campaign cell: its scenario (:func:`cell_scenario`) and its csv row (:func:`run_cell`),
for every backend (in this process, in a local worker process, in a Ray worker).

What the cells of a campaign share is built once per process, not once per cell:

* the scenario file and the task variants (per file, number of variants and seed);
* a cell's set-up (:func:`cell_setup`): the scenario with the task variant and the start
  applied, per ``(scenario, task variant, start)``; below it, per process too, the arm
  compiled with its brakes and its kinematics (:mod:`ftcontrol.sim.physics`), the start
  configuration's self-motion search (:func:`~ftcontrol.sim.start.start_configuration`),
  the target path and its samples (:mod:`ftcontrol.sim.path_cache`), the ``ft-limits``
  certificate and the numba kernels;
* the simulation before the failure: cells with the same :func:`prefix_key` (strategy,
  seed, task variant, start; they differ only in their failures) follow the same
  trajectory until their first failure, so a cell failing at ``t`` goes on from the
  checkpoint (:class:`~ftcontrol.sim.run_state.RunCheckpoint`) that an earlier cell of its
  group left at ``t`` or before, and leaves one at ``t`` for the next (the cells of
  a group run in order of failure time, :func:`sharing_order`, the no-failure cell last).

A cell's row depends on none of these caches: it is bit-identical whatever ran before it in
the process (the tests and ``benchmarks/campaign_rows.py`` check it, with ``share=False``
the plain per-cell computation).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, NamedTuple

from ftcontrol.experiments.campaign.plan import Cell
from ftcontrol.errors import SimulationDiverged
from ftcontrol.experiments.campaign.store import METRIC_COLUMNS, diverged_error, flatten_summary
from ftcontrol.io.signals import busy
from ftcontrol.memo import LRUCache, file_stamp
from ftcontrol.sim.scenario import Scenario, load_scenario
from ftcontrol.sim.run_state import RunCheckpoint

__all__ = ["CHECKPOINTS_PER_GROUP", "HISTORY_SOLVERS", "PREFIX_GROUPS", "SETUP_CACHE_SIZE", "CellSetup", "cell_scenario",
           "cell_setup", "prefix_key", "run_cell", "run_cell_payload", "run_cell_payloads", "sharing_order"]

CellPayload = tuple[str, dict[str, Any]]
"""A picklable cell: ``(scenario path, dataclasses.asdict(cell))``."""

SETUP_CACHE_SIZE = 256
"""Cell set-ups kept per process (least recently used dropped first)."""

PREFIX_GROUPS = 8
"""Groups of cells (:func:`prefix_key`) whose checkpoints are kept per process."""

CHECKPOINTS_PER_GROUP = 4
"""Checkpoints kept per group (the latest failure times: the cells of a group run in
order of failure time)."""

HISTORY_SOLVERS: tuple[str, ...] = ("osqp",)
"""QP solvers warm-started from the previous step's solution: a step's solution then
depends on the run's whole history, not only on its state, so such cells are not resumed
from another cell's checkpoint (each runs from the start)."""


_SCENARIO_CACHE: dict[str, Scenario] = {}


def _load_cached(path: str) -> Scenario:
    sc = _SCENARIO_CACHE.get(path)
    if sc is None:
        sc = load_scenario(path)
        _SCENARIO_CACHE[path] = sc
    return sc


def _variants_cached(path: str, tasks: int, seed: int) -> list[Any]:
    """The campaign's task variants, drawn once per process (deterministic in the seed)."""
    from ftcontrol.experiments.campaign.tasks import draw_task_variants

    key = (path, tasks, seed)
    if key not in _VARIANTS:
        _VARIANTS[key] = draw_task_variants(_load_cached(path).with_overrides(failures=[]), tasks, seed)
    return _VARIANTS[key]


_VARIANTS: dict[tuple[str, int, int], list[Any]] = {}


class CellSetup(NamedTuple):
    """What the cells of one ``(scenario file, task variant, start)`` share.

    Attributes:
        scenario: the scenario with the task variant's path and start configuration and the
            start search applied (no failures, the file's seed).
        task_params: the ``task_params`` column (the variant's parameters as JSON; empty
            for the scenario's own task).
    """

    scenario: Scenario
    task_params: str


def _build_setup(scenario_path: str, task: int, tasks: int, task_seed: int, start: str, limits: str) -> CellSetup:
    from ftcontrol.experiments.campaign.tasks import apply_variant

    sc = _load_cached(scenario_path)
    if limits:  # the campaign's --limit entries, after the file's own
        sc = sc.with_overrides(limits=[*(d.declaration() for d in sc.limits), *json.loads(limits)])
    params = ""
    if task >= 0:
        v = _variants_cached(scenario_path, tasks, task_seed)[task]
        sc = apply_variant(sc, v)
        params = json.dumps({k: round(float(x), 6) for k, x in v.params.items()}, separators=(",", ":"), sort_keys=True)
    if start != "scenario":
        init = sc.initial.model_dump()
        base = sc.initial.resolved_mode
        init.update(mode="optimize", optimize_search=start,
                    optimize_from=init.get("optimize_from") or ("q" if base in ("q", "optimize") and init.get("q") else "keyframe"))
        sc = sc.with_overrides(initial=init)
    return CellSetup(sc, params)


_SETUPS: LRUCache[tuple[str, int, int, int, str, str], CellSetup] = LRUCache(SETUP_CACHE_SIZE)


def cell_setup(scenario_path: str, cell: Cell) -> CellSetup:
    """The set-up of ``cell`` (its scenario without failures), built once per process for
    each ``(scenario file, task variant of tasks drawn from task_seed, start, added limits)``."""
    key = (scenario_path, cell.task, cell.tasks if cell.task >= 0 else 0, cell.task_seed if cell.task >= 0 else 0,
           cell.start, cell.limits)
    return _SETUPS.get_or_make(key, lambda: _build_setup(*key))


def cell_scenario(scenario_path: str, cell: Cell) -> tuple[Scenario, dict[str, Any]]:
    """The scenario of one cell (its task variant, start and failures applied) and the
    cell's coordinate columns."""
    setup = cell_setup(scenario_path, cell)
    cols = {"cell_id": cell.cell_id, "strategy": cell.strategy, "failed_joints": "+".join(cell.joints),
            "failure_time": cell.time, "seed": cell.seed, "task": cell.task if cell.task >= 0 else None,
            "start": cell.start, "task_params": setup.task_params, "mode": cell.mode if cell.joints else "",
            "detection_delay": cell.detection_delay if cell.joints else None}
    return setup.scenario.with_overrides(failures=cell.failures(), seed=cell.seed), cols


# ---------------------------------------------------------------------------- shared prefixes
def prefix_key(cell: Cell) -> tuple[Any, ...]:
    """The cell's group: cells with the same key differ only in their failures (joints,
    time, mode, detection delay), so they follow the same trajectory until the first one."""
    return (cell.task, cell.tasks, cell.task_seed, cell.start, cell.seed, cell.strategy, cell.limits)


def sharing_order(cells: Iterable[Cell]) -> list[Cell]:
    """``cells`` in the order that shares most (see the module docstring): group by group
    (:func:`prefix_key`), each group's cells by failure time, the no-failure cell last."""
    return sorted(cells, key=lambda c: (prefix_key(c), math.inf if c.time is None else c.time, c.cell_id))


_PREFIXES: LRUCache[tuple[Any, ...], dict[float, RunCheckpoint]] = LRUCache(PREFIX_GROUPS)
"""Per group (scenario file, model file stamp and :func:`prefix_key`): checkpoints by the failure time they
were taken for (each at the start of the control step at or just before it)."""


def _prefix_options(scenario_path: str, cell: Cell, scenario: Scenario) -> dict[str, Any]:
    """The ``run_scenario`` options of a cell that shares its group's prefix: the latest
    checkpoint at or before its failure to go on from, and where to leave its own."""
    if scenario.controller.solver in HISTORY_SOLVERS:
        return {}
    try:  # the model file too: the arm's cache follows its edits, so must the checkpoints
        model = file_stamp(scenario.model_path)
    except OSError:
        return {}
    group = _PREFIXES.get_or_make((scenario_path, model, *prefix_key(cell)), dict)
    t = math.inf if cell.time is None else float(cell.time)
    opts: dict[str, Any] = {}
    before = [x for x in group if x <= t]
    if before:
        opts["resume"] = group[max(before)]
    if math.isfinite(t) and t not in group:
        def keep(cp: RunCheckpoint) -> None:
            group[t] = cp
            for old in sorted(group)[: max(0, len(group) - CHECKPOINTS_PER_GROUP)]:
                del group[old]

        opts.update(checkpoint_at=t, on_checkpoint=keep)
    return opts


def run_cell(scenario_path: str, cell: Cell, *, share: bool = True) -> dict[str, Any]:
    """Run one cell (loading the scenario file in this process) and return its csv row.

    With ``share`` (default) the cell goes on from a checkpoint of its group left by an
    earlier cell in this process, where one applies (module docstring); the row is the
    same as without (``share=False``: the cell simulated from its start).

    A simulation that raises leaves the metrics empty and the message in ``error``; one that
    diverges keeps the metrics up to the divergence (``complete`` false) and its ``error``
    says ``diverged at t = ... s (MuJoCo: ...)`` (:func:`~.store.is_diverged`); a Ctrl-C
    propagates.
    """
    from ftcontrol.experiments.runner import run_scenario

    row: dict[str, Any] = {"cell_id": cell.cell_id, "strategy": cell.strategy, "failed_joints": "+".join(cell.joints),
                           "failure_time": cell.time, "seed": cell.seed, "start": cell.start}
    try:
        scc, cols = cell_scenario(scenario_path, cell)
        row.update(cols)
        opts = _prefix_options(scenario_path, cell, scc) if share else {}
        res = run_scenario(scc, strategy=cell.strategy, out_dir=None, log=False, **opts)
        row.update(flatten_summary(res.summary))
        row["error"] = ""
    except KeyboardInterrupt:
        raise
    except SimulationDiverged as exc:  # metrics up to the divergence, and the row says it diverged
        row.update(flatten_summary(exc.summary or {}))
        row["error"] = diverged_error(exc.time, exc.warning)
    except Exception as exc:  # a numerical failure of one cell must not stop the campaign
        row.update({k: None for k in METRIC_COLUMNS})
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    return row


def run_cell_payload(payload: CellPayload) -> dict[str, Any]:
    """Picklable worker entry point: the row of ``(scenario path, asdict(cell))``, run as a
    worker's task (:func:`~ftcontrol.io.signals.busy`)."""
    path, c = payload
    with busy():
        return run_cell(path, Cell(**{**c, "joints": tuple(c["joints"])}))


def run_cell_payloads(path: str, cells: Sequence[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """The rows of several cells of one scenario file (``asdict`` of each), yielded one by
    one as each finishes: a batch of cells for one remote task that streams its rows back."""
    for c in cells:
        yield run_cell_payload((path, c))
