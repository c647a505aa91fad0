"""Run one scenario end to end: build, simulate, write ``run.rrd`` and ``summary.json``."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ftcontrol.control.limits import Limit
from ftcontrol.errors import SimulationDiverged
from ftcontrol.io.atomic import atomic_write_json
from ftcontrol.io.filenames import PARTIAL_RRD, RUN_RRD, SUMMARY_JSON
from ftcontrol.io.signals import Interrupted, deferred, pending, raise_if_pending
from ftcontrol.io.summary import summarize
from ftcontrol.sim.feasibility import run_warnings
from ftcontrol.sim.run_state import RunCheckpoint
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.simulation import Simulation, build_simulation
from ftcontrol.sim.start_search import start_measure
from ftcontrol.sim.trace import RunTrace

if TYPE_CHECKING:
    from ftcontrol.io.recording import RunRecording

__all__ = ["PARTIAL_RRD_NAME", "RRD_NAME", "RunResult", "run_scenario", "summary_of"]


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


def summary_of(sim: Simulation, rec: RunTrace, status: str | None = None, *, error: str | None = None) -> dict[str, Any]:
    """The summary of a finished (or interrupted) simulation, as ``summary.json`` holds it
    (:meth:`~ftcontrol.io.summary_schema.Summary.dump`); of a diverged one (MuJoCo found the
    physics unstable) ``"status": "diverged"``, with an event giving the time and MuJoCo's
    warning; ``error``: a failed run's exception (one line)."""
    sc = sim.scenario
    kin = sim.kinematics
    dv = sim.divergence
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
        status=status or (None if dv is None else "diverged"),
        recovery_window=sc.recovery_window,
        start_measure=start_measure(kin, sim.controller.config, sim.q0),
        max_joint_speed=sim.max_joint_speed.tolist() if sim.max_joint_speed.size else None,
        warnings=run_warnings(sim, rec),  # infeasible before any failure: why (ftcontrol.sim.feasibility)
        events=[] if dv is None else [{"field": "physics", "reason": dv.message, "time": dv.time, "warning": dv.warning}],
        error=error,
    ).dump()


RRD_NAME, PARTIAL_RRD_NAME = RUN_RRD, PARTIAL_RRD  # names: ftcontrol.io.filenames
"""While a run is simulated its recording is streamed to ``run.partial.rrd``; it is renamed
``run.rrd`` when the run ends (complete, interrupted or failed). Only a process killed with
SIGKILL (or a power cut) leaves ``run.partial.rrd``, readable up to its last chunk, beside a
``summary.json`` whose ``status`` is still ``"running"``."""


CHUNK_WALL = 0.25
"""Wall-clock seconds between two chunks of a streamed recording (at most this much of a
run's work is lost to a SIGKILL; a live viewer is updated at least this often)."""


def run_scenario(
    scenario: Scenario,
    *,
    strategy: str | None = None,
    out_dir: str | Path | Callable[[], Path] | None = None,
    log: bool = True,
    spawn: bool = False,
    connect: str | None = None,
    progress: bool = False,
    recording_name: str | None = None,
    chunk_time: float | None = None,
    chunk_wall: float | None = CHUNK_WALL,
    on_live_message: Callable[[str], None] | None = None,
    limits: Sequence[Limit | Mapping[str, Any]] = (),
    resume: RunCheckpoint | None = None,
    checkpoint_at: float | None = None,
    on_checkpoint: Callable[[RunCheckpoint], None] | None = None,
) -> RunResult:
    """Build and run ``scenario``, streaming ``out_dir/run.rrd`` (if ``log``) and writing
    ``out_dir/summary.json`` (if ``out_dir``).

    All input validation happens before any file is written. The recording is streamed
    while the run is simulated (and to a live viewer with ``spawn`` / ``connect``), a chunk
    every ``chunk_wall`` seconds of wall-clock time (and/or every ``chunk_time`` simulated
    seconds; see :meth:`~ftcontrol.sim.simulation.Simulation.run`), so that a killed process
    loses at most about that much work and a live viewer is updated as often; ``summary.json`` is written at the start with
    ``"status": "running"`` and replaced at the end. An interrupted run (Ctrl-C, SIGTERM,
    SIGHUP) still writes a readable recording and a summary with ``"complete": false``
    (``"status": "interrupted"``), then re-raises :class:`KeyboardInterrupt` (so that a
    caller looping over runs, such as a campaign, stops too). The final writes hold
    further signals until they are done.
    A run that MuJoCo finds unstable (:mod:`ftcontrol.sim.divergence`) ends there: its
    summary says ``"status": "diverged"`` (the time and MuJoCo's warning in ``events``) and
    :class:`~ftcontrol.errors.SimulationDiverged` is raised, carrying that summary.

    Args:
        out_dir: the output folder (a path or a string), or a function creating it, called once the scenario is
            validated (so that nothing is created for a bad scenario).
        limits: more limits for the controller, besides the scenario's ``[[limits]]``: limit
            objects or declarations such as ``{"type": "joint-velocity", "max": 0.05}`` (see
            :func:`~ftcontrol.sim.simulation.build_simulation`).
        on_live_message: receives the one-line reason when no live viewer could be opened
            (default: printed on stderr).
        resume, checkpoint_at, on_checkpoint: go on from a checkpoint of a run of the
            same scenario with later failures, and/or leave one at a time (s); see
            :meth:`~ftcontrol.sim.simulation.Simulation.run` (a campaign's cells share
            their simulation up to their failure this way).
    """
    sim = build_simulation(scenario, strategy=strategy, limits=limits)
    if connect is not None:
        from ftcontrol.io.rerun_live import check_connect_url

        check_connect_url(connect)  # a malformed URL: an error before anything is written
    if callable(out_dir):
        out_dir = out_dir()
    elif isinstance(out_dir, str):
        out_dir = Path(out_dir)
    name = recording_name or f"{scenario.display_name} [{sim.controller.config.strategy}]"
    summary_path = None if out_dir is None else out_dir / SUMMARY_JSON
    with deferred(raise_at_end=False):  # a signal now stops the run before its first step
        streamer = _open_streamer(sim, out_dir, log, spawn, connect, name, on_live_message)
        if summary_path is not None:
            atomic_write_json(summary_path, summary_of(sim, sim_empty_trace(sim), "running"))

    def on_chunk(rec: RunTrace, start: int, stop: int, events: list[Any]) -> None:
        if streamer is not None:
            with deferred():
                streamer.append(rec, streamer.sent, stop, events)

    try:
        if pending() is not None:
            raise Interrupted(pending() or int(signal.SIGINT))
        rec = _simulate(sim, progress, on_chunk, chunk_time, chunk_wall,
                        dict(resume=resume, checkpoint_at=checkpoint_at, on_checkpoint=on_checkpoint))
    except KeyboardInterrupt:  # before or around the simulation's own loop
        sim.record = getattr(sim, "record", None) or sim_empty_trace(sim)
        sim.complete = False
        rec = sim.record
    except Exception as exc:  # a numerical failure: keep what was streamed, say why
        with deferred():
            _close_streamer(streamer, sim, out_dir, sim.record, complete=False)
            if summary_path is not None:
                atomic_write_json(summary_path, summary_of(sim, sim.record.trim(), "failed",
                                                           error=f"{type(exc).__name__}: {exc}"))
        raise
    with deferred():
        _close_streamer(streamer, sim, out_dir, rec, complete=sim.complete)  # in place before the summary says so
        rec = rec.trim()
        summary = summary_of(sim, rec)
        if summary_path is not None:
            atomic_write_json(summary_path, summary)
    rrd_path = out_dir / RRD_NAME if (streamer is not None and out_dir is not None and log) else None
    if sim.divergence is not None:
        raise _diverged(sim, summary, summary_path)
    if not sim.complete:
        raise Interrupted(pending() or int(signal.SIGINT))
    return RunResult(summary, rec, sim, rrd_path, summary_path)


def _diverged(sim: Simulation, summary: dict[str, Any], summary_path: Path | None) -> SimulationDiverged:
    """The one-line error of a run MuJoCo found unstable (its summary says ``"diverged"``)."""
    dv = sim.divergence
    assert dv is not None
    where = f"; {summary_path} says \"status\": \"diverged\"" if summary_path is not None else ""
    msg = (f"the run [{sim.controller.config.strategy}] {dv.message}: the model is unstable at timestep "
           f"{float(sim.model.opt.timestep):g} s with these gains (a smaller timestep, softer actuators or more "
           f"damping){where}")
    return SimulationDiverged(msg, source=sim.scenario.source, field="[model].path", time=dv.time, warning=dv.warning,
                              summary=summary)


def sim_empty_trace(sim: Simulation) -> RunTrace:
    """An empty trace of the simulation's arm (the summary written when a run starts)."""
    return RunTrace.allocate(sim.kinematics.joint_names, 0)


def _simulate(sim: Simulation, progress: bool, on_chunk: Any, chunk_time: float | None, chunk_wall: float | None,
              prefix: dict[str, Any] | None = None) -> RunTrace:
    """Run the simulation with stop signals held and checked between control steps, so that
    a signal never interrupts MuJoCo, numba or a write half-way (it stops the run within one
    control step)."""
    end = sim.scenario.end_time

    def check(t: float, bar_update: Any = None) -> None:
        if bar_update is not None:
            bar_update(t)
        raise_if_pending()

    with deferred(raise_at_end=False):
        if not progress:
            return sim.run(progress=check, on_chunk=on_chunk, chunk_time=chunk_time, chunk_wall=chunk_wall, **(prefix or {}))
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.completed:.2f}/{task.total:.2f} s sim"),
            TimeRemainingColumn(), transient=True,
        ) as bar:
            tid = bar.add_task(f"{sim.scenario.display_name} [{sim.controller.config.strategy}]", total=end)
            return sim.run(progress=lambda t: check(t, lambda x: bar.update(tid, completed=min(x, end))),
                           on_chunk=on_chunk, chunk_time=chunk_time, chunk_wall=chunk_wall, **(prefix or {}))


def _open_streamer(
    sim: Simulation, out_dir: Path | None, log: bool, spawn: bool, connect: str | None, name: str,
    on_live_message: Callable[[str], None] | None,
) -> RunRecording | None:
    """The run's recording (file ``run.partial.rrd`` and/or a live viewer), or None."""
    live = None
    if spawn or connect:
        from ftcontrol.io.rerun_live import open_live

        viewer = open_live(spawn=spawn, connect=connect)
        if viewer.message is not None:
            where = f"; the recording is still written to {out_dir / RRD_NAME}" if (out_dir is not None and log) else ""
            (on_live_message or _print_err)(f"ftcontrol: no live viewer: {viewer.message}{where}")
        live = viewer.url
    path = out_dir / PARTIAL_RRD_NAME if (out_dir is not None and log) else None
    if path is None and live is None:
        return None
    from ftcontrol.io.recording import RecordingMeta, open_recording

    meta = RecordingMeta(model=sim.model, model_path=sim.scenario.model_path, kinematics=sim.kinematics,
                         recording_name=name, target_path_points=sim.path.positions(400))
    return open_recording(meta, path, live=live)


def _close_streamer(streamer: RunRecording | None, sim: Simulation, out_dir: Path | None, rec: RunTrace, *,
                    complete: bool) -> None:
    """Send the rows not streamed yet and the closing part, and rename the file into place."""
    if streamer is None:
        return
    from ftcontrol.io.recording import RecordingWriteError

    try:
        streamer.append(rec, streamer.sent, rec.size, rec.failures, flush=False)  # close flushes
    except BaseException:
        with contextlib.suppress(RecordingWriteError):  # the error raised already says it
            streamer.close(complete=False)
        raise
    streamer.close(complete=complete)
    if out_dir is not None and (out_dir / PARTIAL_RRD_NAME).exists():
        os.replace(out_dir / PARTIAL_RRD_NAME, out_dir / RRD_NAME)


def _print_err(msg: str) -> None:
    print(msg, file=sys.stderr)
