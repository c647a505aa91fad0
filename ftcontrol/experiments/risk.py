"""The risk map of a scenario: for every joint and every failure instant of the path, is a
lock of that joint at that instant, under the nominal motion of a chosen strategy,
survivable (the joints left can still follow the rest of the path) or fatal?

The *nominal motion* is the scenario run without its ``[[failures]]`` under the strategy
(MuJoCo physics, :func:`~ftcontrol.experiments.runner.run_scenario`): its joint angles
``q(t_k)`` at ``K`` evenly spaced instants ``t_k = k T / K``, ``k = 0 .. K - 1`` (``T`` the
path's duration). A *judge* gives the ``(joints x K)`` verdicts:

* :class:`OracleJudge` (default): the reachability oracle
  (:func:`ftcontrol.planning.oracle.survival_map`): reduced-arm continuation from ``q(t_k)``
  with joint ``i`` frozen, through the rest of the path, within the joint ranges and speed
  limits and (with ``[[obstacles]]``) the obstacle margin. A survivable cell is a witness;
  a fatal one is exact where the reduced arm is not redundant (the default iiwa pose task,
  the planar 3R) and "the continuation found no way" where it still is.
* :class:`SimulationJudge`: dense simulation, one campaign cell per grid cell: the scenario
  with joint ``i`` locked at ``t_k`` under the strategy, survivable when ``task_recovered``.
  Slow (one run per cell); used to validate the oracle on a few cells and as the judge a
  different oracle can replace (any object with the :class:`LockJudge` method).

:func:`risk_map` computes a :class:`RiskMap`; :func:`write_risk` writes ``risk.json``,
``risk_map.png`` and the nominal run's ``run.rrd`` (with the risk map as a plot,
:func:`ftcontrol.io.rerun_risk.log_risk_map`) and ``summary.json``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from ftcontrol.errors import InputError
from ftcontrol.experiments.runner import RunResult, run_scenario
from ftcontrol.io.atomic import atomic_path, atomic_write_json
from ftcontrol.io.filenames import PARTIAL_RRD, RISK_JSON, RISK_PNG, RUN_RRD, SUMMARY_JSON
from ftcontrol.sim.scenario import Scenario

__all__ = [
    "DEFAULT_INSTANTS",
    "RISK_JSON",
    "RISK_PNG",
    "LockGrid",
    "LockJudge",
    "Nominal",
    "OracleJudge",
    "RiskMap",
    "SimulationJudge",
    "nominal_motion",
    "plot_risk_map",
    "risk_map",
    "write_risk",
]

FloatArray = NDArray[np.float64]

DEFAULT_INSTANTS = 40
"""Failure instants of a risk map by default (``K``)."""
"""The risk map's file names in its output folder."""
MAX_INSTANTS = 2000
"""Most failure instants a risk map may have."""


class Nominal(NamedTuple):
    """The nominal motion: the scenario run without failures under ``strategy``.

    Attributes:
        scenario: the scenario as run (no ``[[failures]]``).
        strategy: the strategy's name.
        result: the run (summary, per-step trace, simulation).
    """

    scenario: Scenario
    strategy: str
    result: RunResult

    def q_at(self, times: FloatArray) -> FloatArray:
        """``(len(times), n)`` the measured joint angles at ``times`` (s; linear
        interpolation between control steps)."""
        rec = self.result.record
        return np.stack([np.interp(times, rec.t, rec.q[:, j]) for j in range(rec.q.shape[1])], axis=1)


class LockGrid(NamedTuple):
    """A judge's verdicts.

    Attributes:
        survives: ``(J, K)`` bool.
        reasons: ``J x K`` why a fatal cell is fatal (``""`` where it survives).
        first_failing_time: ``(J, K)`` the time (s) from which the path is lost (NaN where
            it survives or the judge cannot say).
    """

    survives: NDArray[np.bool_]
    reasons: tuple[tuple[str, ...], ...]
    first_failing_time: FloatArray


class LockJudge(Protocol):
    """What decides a grid of locks (the oracle, dense simulation, or yours)."""

    @property
    def name(self) -> str:
        """The judge's name (in ``risk.json`` and the plot's title)."""

    def judge(self, nominal: Nominal, joints: Sequence[int], times: FloatArray) -> LockGrid:
        """The verdicts of a lock of each joint (indices into the arm's joints) at each of
        ``times`` (s, ``t_k = k T / K``) under ``nominal``."""


@dataclass(frozen=True)
class OracleJudge:
    """The reachability oracle (:mod:`ftcontrol.planning.oracle`) as a judge: the path at
    ``K s + 1`` samples (``s = ceil(samples / K)``: at least ``samples`` intervals, the
    grid's instants among them; the continuation's steps must stay within the joints' speed
    and jump bounds), the arm's speed limits, the scenario's obstacles
    (:class:`~ftcontrol.sim.obstacles.Clearance`)."""

    name: str = "oracle"
    samples: int = 96

    def judge(self, nominal: Nominal, joints: Sequence[int], times: FloatArray) -> LockGrid:
        from ftcontrol.control.limits.obstacles import DEFAULT_MARGIN
        from ftcontrol.planning.oracle import build_reach_problem, survival_map
        from ftcontrol.sim.clearance import Clearance
        from ftcontrol.sim.obstacles import obstacle_limit

        sim = nominal.result.simulation
        K = int(times.size)
        clearance, margin = None, 0.0
        decl = obstacle_limit(nominal.scenario)
        if decl is not None:
            query = Clearance(sim.kinematics, float(decl.get("margin", DEFAULT_MARGIN)))
            clearance, margin = query, query.margin
        step = max(1, math.ceil(self.samples / K))  # the path at least `samples` intervals, the instants among them
        problem = build_reach_problem(sim.kinematics, sim.path, samples=K * step, speed=sim.controller.velocity_limits,
                                      clearance=clearance, clearance_margin=margin)
        if not np.allclose(problem.times[:-1:step], times, atol=1e-9):
            raise ValueError("the oracle judges instants t_k = k T / K only")
        m = survival_map(problem, nominal.q_at(problem.times), joints=list(joints), instants=range(0, K * step, step))
        first = np.where(m.first_failing >= 0, problem.times[np.maximum(m.first_failing, 0)], math.nan)
        return LockGrid(m.survives.copy(), m.reasons, first)


@dataclass(frozen=True)
class SimulationJudge:
    """Dense simulation as a judge: each cell is a run of the scenario with that joint
    locked at that time under the nominal's strategy (a campaign cell with the scenario's
    start), survivable when its ``task_recovered`` is true."""

    name: str = "simulation"

    def judge(self, nominal: Nominal, joints: Sequence[int], times: FloatArray) -> LockGrid:
        names = nominal.result.simulation.kinematics.joint_names
        ok = np.zeros((len(joints), times.size), dtype=bool)
        reasons: list[tuple[str, ...]] = []
        for a, j in enumerate(joints):
            row = []
            for b, t in enumerate(times):
                cell = nominal.scenario.with_overrides(failures=[{"joint": names[j], "time": float(t), "mode": "locked"}])
                summary = run_scenario(cell, strategy=nominal.strategy, log=False).summary
                ok[a, b] = summary.get("task_recovered") is True
                row.append("" if ok[a, b] else "task lost")
            reasons.append(tuple(row))
        return LockGrid(ok, tuple(reasons), np.full(ok.shape, math.nan))


def nominal_motion(sc: Scenario, strategy: str | None = None) -> Nominal:
    """Run ``sc`` without its failures under ``strategy`` (default: the scenario's)."""
    name = strategy or sc.controller.strategy
    free = sc.with_overrides(failures=[])
    return Nominal(free, name, run_scenario(free, strategy=name, log=False))


@dataclass(frozen=True)
class RiskMap:
    """The ``(joint x failure instant)`` grid of one scenario under one strategy's nominal motion.

    Attributes:
        scenario: the scenario's name.
        strategy: the strategy whose nominal motion is judged.
        judge: the judge's name (``oracle``, ``simulation``).
        joint_names: ``(J,)`` the joints (rows), the arm's order.
        times: ``(K,)`` the failure instants (s), ``t_k = k T / K``.
        duration: ``T`` (s).
        survives: ``(J, K)`` bool, True where the lock is survivable.
        reasons: ``J x K`` why a fatal cell is fatal.
        first_failing_time: ``(J, K)`` s, NaN where unknown or survivable.
        nominal_completed: whether the nominal motion (no failure) completed the task.
    """

    scenario: str
    strategy: str
    judge: str
    joint_names: tuple[str, ...]
    times: FloatArray
    duration: float
    survives: NDArray[np.bool_]
    reasons: tuple[tuple[str, ...], ...]
    first_failing_time: FloatArray
    nominal_completed: bool

    @property
    def fatal(self) -> NDArray[np.bool_]:
        """``(J, K)`` True where the lock is fatal."""
        return ~self.survives

    @property
    def fatal_fraction(self) -> float:
        """Share of the grid's cells that are fatal."""
        return float(self.fatal.mean())

    def cell(self, joint: str, time: float) -> tuple[bool, float]:
        """``(survives, t_k)`` of the cell of ``joint`` whose instant is nearest to ``time``."""
        k = int(np.argmin(np.abs(self.times - time)))
        return bool(self.survives[self.joint_names.index(joint), k]), float(self.times[k])

    def to_json(self) -> dict[str, Any]:
        """The ``risk.json`` document."""
        per_joint = {j: {"fatal_fraction": float(self.fatal[a].mean()),
                         "fatal_times": [round(float(t), 9) for t in self.times[self.fatal[a]]]}
                     for a, j in enumerate(self.joint_names)}
        return {
            "scenario": self.scenario, "strategy": self.strategy, "judge": self.judge,
            "joints": list(self.joint_names), "times": [round(float(t), 9) for t in self.times],
            "duration": self.duration, "cell_width": self.duration / self.times.size,
            "survives": self.survives.astype(bool).tolist(),
            "reasons": [list(r) for r in self.reasons],
            "first_failing_time": [[None if not math.isfinite(x) else round(float(x), 9) for x in row]
                                   for row in self.first_failing_time],
            "fatal_cells": int(self.fatal.sum()), "cells": int(self.survives.size),
            "fatal_fraction": self.fatal_fraction, "per_joint": per_joint,
            "nominal_completed": self.nominal_completed,
        }


def risk_map(sc: Scenario, strategy: str | None = None, *, instants: int = DEFAULT_INSTANTS,
             judge: LockJudge | None = None, nominal: Nominal | None = None) -> tuple[RiskMap, Nominal]:
    """The risk map of ``sc`` under ``strategy``'s nominal motion (module docstring).

    Args:
        instants: ``K``, the failure instants ``t_k = k T / K``.
        judge: :class:`OracleJudge` (default) or another :class:`LockJudge`.
        nominal: a nominal motion already run (:func:`nominal_motion`).

    Raises:
        InputError: ``instants`` out of 1..2000; the scenario's errors (one line).
    """
    if not 1 <= int(instants) <= MAX_INSTANTS:
        raise InputError(f"must be in 1..{MAX_INSTANTS}, got {instants}", field="--instants")
    nom = nominal or nominal_motion(sc, strategy)
    kin = nom.result.simulation.kinematics
    T = float(nom.scenario.duration)
    times = np.asarray(np.arange(int(instants)) * (T / int(instants)), dtype=np.float64)
    grid = (judge or OracleJudge()).judge(nom, list(range(kin.n)), times)
    risk = RiskMap(nom.scenario.display_name, nom.strategy, (judge or OracleJudge()).name, tuple(kin.joint_names), times, T,
                   np.asarray(grid.survives, dtype=bool), grid.reasons, np.asarray(grid.first_failing_time, dtype=float),
                   bool(nom.result.summary.get("task_completed")))
    return risk, nom


def plot_risk_map(risk: RiskMap, path: Path) -> Path:
    """``risk_map.png`` (atomically): one row per joint (``j1`` at the top), one column per
    failure instant spanning ``[t_k, t_k + T/K)``; fatal cells dark red, survivable ones pale;
    each row's share of fatal instants at its right."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    J, K = risk.survives.shape
    fig = Figure(figsize=(max(7.0, min(14.0, 3.0 + 0.12 * K)), 1.6 + 0.42 * J), layout="constrained")
    ax = fig.add_subplot()
    cmap = ListedColormap(["#eef3ee", "#c0161b"])  # survivable, fatal
    width = risk.duration / K
    ax.imshow(risk.fatal.astype(float), aspect="auto", cmap=cmap, vmin=0, vmax=1, interpolation="nearest",
              extent=(0.0, risk.duration, J - 0.5, -0.5))
    for x in np.arange(1, K) * width:  # thin cell borders
        ax.axvline(x, color="white", lw=0.4)
    for y in np.arange(J - 1) + 0.5:
        ax.axhline(y, color="white", lw=1.5)
    ax.set_yticks(range(J), list(risk.joint_names))
    ax.set_ylabel("locked joint")
    ax.set_xlabel("failure instant: the joint locks at this time (s)")
    ax.set_xlim(0.0, risk.duration)
    right = ax.secondary_yaxis("right")
    right.set_yticks(range(J), [f"{100 * risk.fatal[a].mean():.0f}% fatal" for a in range(J)])
    right.tick_params(length=0)
    n_fatal = int(risk.fatal.sum())
    ax.set_title(f"Risk map: {risk.scenario}, nominal motion of {risk.strategy} ({risk.judge})\n"
                 f"{n_fatal} of {risk.survives.size} locks fatal ({J} joints x {K} instants, every {width:.3g} s)",
                 fontsize=10)
    fig.legend(handles=[Patch(color="#c0161b", label="fatal: after this lock the joints left cannot follow the rest of the path"),
                        Patch(facecolor="#eef3ee", edgecolor="0.6", label="survivable")],
               loc="outside lower center", ncol=2, frameon=False, fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    return Path(path)


def write_risk(risk: RiskMap, nominal: Nominal, folder: Path, *, log: bool = True) -> list[Path]:
    """Write ``risk.json``, ``risk_map.png``, the nominal run's ``summary.json`` and (``log``)
    its recording ``run.rrd`` with the risk map plotted (:func:`ftcontrol.io.rerun_risk.log_risk_map`)."""
    folder = Path(folder)
    png = plot_risk_map(risk, folder / RISK_PNG)
    out = [atomic_write_json(folder / RISK_JSON, risk.to_json()), png,
           atomic_write_json(folder / SUMMARY_JSON, nominal.result.summary)]
    if log:
        out.append(_write_recording(risk, nominal, folder, png.read_bytes()))
    return out


def _write_recording(risk: RiskMap, nominal: Nominal, folder: Path, png: bytes) -> Path:
    from ftcontrol.io.recording import RecordingMeta, open_recording
    from ftcontrol.io.rerun_risk import log_risk_map

    sim, rec = nominal.result.simulation, nominal.result.record
    meta = RecordingMeta(model=sim.model, model_path=nominal.scenario.model_path, kinematics=sim.kinematics,
                         recording_name=f"{risk.scenario} [{risk.strategy}] risk map",
                         target_path_points=sim.path.positions(400))
    partial, final = folder / PARTIAL_RRD, folder / RUN_RRD
    sink = open_recording(meta, partial)
    sink.append(rec, 0, rec.size, rec.failures, flush=False)
    log_risk_map(sink, risk.joint_names, risk.times, risk.survives, risk.duration, png=png)
    sink.close(complete=True)
    os.replace(partial, final)
    return final
