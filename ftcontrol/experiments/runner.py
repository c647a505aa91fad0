"""Run one scenario end to end: build, simulate, write ``run.rrd`` and ``summary.json``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ftcontrol.sim.trace import RunTrace
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.simulation import Simulation, build_simulation
from ftcontrol.io.atomic import atomic_path, atomic_write_json
from ftcontrol.io.summary import summarize

__all__ = ["RunResult", "run_scenario", "summary_of"]


@dataclass
class RunResult:
    """Outcome of :func:`run_scenario`.

    Attributes:
        summary: the ``summary.json`` dictionary.
        record: the per-step time series.
        simulation: the simulation object (model, kinematics, controller).
        rrd_path, summary_path: files written (None when not written).
    """

    summary: dict[str, Any]
    record: RunTrace
    simulation: Simulation
    rrd_path: Path | None
    summary_path: Path | None


def summary_of(sim: Simulation, rec: RunTrace) -> dict[str, Any]:
    """The summary of a finished (or interrupted) simulation."""
    sc = sim.scenario
    kin = sim.kinematics
    return summarize(
        rec,
        scenario=sc.display_name,
        strategy=sim.controller.config.strategy,
        seed=sc.seed,
        model=str(sc.model_path),
        site=kin.site_name,
        task=str(kin.task),
        has_orientation=kin.task.has_orientation,
        scale=kin.scale,
        tolerance=sc.tolerance,
        orientation_tolerance=sc.orientation_tolerance,
        slack_solves=sim.controller.slack_solves,
        wall_time=sim.wall_time,
        complete=sim.complete,
    )


def run_scenario(
    scenario: Scenario,
    *,
    strategy: str | None = None,
    out_dir: Path | None = None,
    log: bool = True,
    spawn: bool = False,
    progress: bool = False,
    recording_name: str | None = None,
) -> RunResult:
    """Build and run ``scenario``; write ``out_dir/run.rrd`` (if ``log``) and
    ``out_dir/summary.json`` (if ``out_dir``). All input validation happens before any
    file is written. An interrupted run (Ctrl-C) still writes a readable recording and a
    summary with ``"complete": false``, then re-raises ``KeyboardInterrupt`` (so that a
    caller looping over runs, such as a campaign, stops too).
    """
    sim = build_simulation(scenario, strategy=strategy)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    end = scenario.end_time
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.completed:.2f}/{task.total:.2f} s sim"),
            TimeRemainingColumn(), transient=True,
        ) as bar:
            tid = bar.add_task(f"{scenario.display_name} [{sim.controller.config.strategy}]", total=end)
            rec = sim.run(progress=lambda t: bar.update(tid, completed=min(t, end)))
    else:
        rec = sim.run()
    rec = rec.trim()
    summary = summary_of(sim, rec)
    rrd_path = summary_path = None
    if out_dir is not None:
        if log:
            from ftcontrol.io.rerun_log import write_recording

            rrd_path = out_dir / "run.rrd"
            with atomic_path(rrd_path) as tmp:
                write_recording(
                    tmp,
                    model=sim.model,
                    model_path=scenario.model_path,
                    kinematics=sim.kinematics,
                    record=rec,
                    recording_name=recording_name or f"{scenario.display_name} [{summary['strategy']}]",
                    target_path_points=sim.path.positions(400),
                    complete=sim.complete,
                )
            if spawn:
                from ftcontrol.io.rerun_log import spawn_viewer

                spawn_viewer(rrd_path)
        summary_path = out_dir / "summary.json"
        atomic_write_json(summary_path, summary)
    if not sim.complete:
        raise KeyboardInterrupt
    return RunResult(summary, rec, sim, rrd_path, summary_path)
