"""``ftcontrol plan``: plan a scenario's failure-tolerant nominal motion and write ``plan.json``.

The plan is the one ``strategy = "ft-plan"`` tracks (:mod:`ftcontrol.planning.planner`, the
same settings unless ``--samples`` / ``--candidates`` change them), from the start
configuration the simulation would use, under the arm's joint speed limits. ``plan.json``
holds the planned ``q(t)``, its score (the single locks it survives, by the reachability
oracle), the minimum-norm nominal's score and motion, the seed lanes' (``seeds``: the local
strategies' nominal motions, each scored the same way; the plan scores at least each), the
per-(joint, instant) verdicts and the planning time (with the seed runs). It is written atomically into a claimed output folder
(:mod:`ftcontrol.io.outdir`: marker, lock, ``--force`` on ftcontrol's folders only).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ftcontrol.control.strategies import get_strategy
from ftcontrol.control.strategies.ftplan import DEFAULT_SECONDARY
from ftcontrol.io.atomic import atomic_write_json
from ftcontrol.io.filenames import PLAN_JSON
from ftcontrol.planning.cache import plan_for
from ftcontrol.sim.clearance import Clearance
from ftcontrol.planning.planner import PLAN_SEARCH, FTPlan
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.simulation import build_simulation, seed_motions

__all__ = ["PLAN_FILE", "plan_document", "plan_scenario"]

PLAN_FILE = PLAN_JSON
"""The file ``ftcontrol plan`` writes."""


def plan_document(sc: Scenario, joint_names: tuple[str, ...], plan: FTPlan) -> dict[str, Any]:
    """The content of ``plan.json``: the scenario, the joints and the plan (radians, seconds)."""
    return {"scenario": sc.display_name, "source": str(sc.source), "joints": list(joint_names),
            "strategy": "ft-plan", **plan.to_dict()}


def plan_scenario(sc: Scenario, out: Callable[[], Path], *, samples: int | None = None,
                  candidates: int | None = None, show: bool = True) -> tuple[FTPlan, Path]:
    """Plan ``sc`` (with a progress bar when ``show``) and write ``out()/plan.json``.

    ``out`` is called once the scenario is validated and the plan made (nothing is written
    for a bad scenario). Returns the plan and the file's path.

    Raises:
        InputError, ScenarioError: a bad scenario, option, or a path the arm cannot follow.
    """
    changes: dict[str, Any] = {k: v for k, v in (("samples", samples), ("candidates", candidates)) if v is not None}
    settings = dataclasses.replace(PLAN_SEARCH, **changes) if changes else PLAN_SEARCH
    secondary = sc.controller.ft_secondary or DEFAULT_SECONDARY
    get_strategy(secondary, field="[controller].ft_secondary")
    sim = build_simulation(sc, strategy=secondary)  # ft-plan's start: its unbound objective is the secondary
    clearance = Clearance.for_scenario(sc) if sc.obstacles else None  # the planned motion keeps clear of them
    plan = _with_progress(lambda progress: plan_for(sim.kinematics, sim.path, sim.q0, sim.controller.velocity_limits,
                                                    settings, progress=progress, clearance=clearance, scenario=sc,
                                                    seed_runner=seed_motions), show)
    path = atomic_write_json(out() / PLAN_FILE, plan_document(sc, sim.kinematics.joint_names, plan))
    return plan, path


def _with_progress(run: Callable[[Callable[[int, int], None] | None], FTPlan], show: bool) -> FTPlan:
    if not show:
        return run(None)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]plan"), BarColumn(), MofNCompleteColumn(), TextColumn("layers"),
                  TimeElapsedColumn(), transient=False, disable=not sys.stderr.isatty()) as bar:
        tid = bar.add_task("", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(tid, completed=done, total=total)

        return run(progress)
