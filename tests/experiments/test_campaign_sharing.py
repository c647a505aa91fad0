"""Campaign cells share their set-up and their simulation up to the failure: the rows are
those of each cell simulated on its own from its start (``run_cell(..., share=False)``),
the set-up is built once per key (not once per cell), and a checkpoint is refused where it
does not apply."""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ftcontrol.core.kinematics as kinematics_module
import ftcontrol.sim.simulation as simulation_module
import ftcontrol.sim.start as start_module
from ftcontrol.experiments.campaign import TIMING_COLUMNS, execute_local, resolve_campaign
from ftcontrol.experiments.campaign.cells import prefix_key, run_cell, sharing_order
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.run_state import RunCheckpoint
from ftcontrol.sim.simulation import Simulation, build_simulation
from conftest import MODELS, SCENARIOS

PLANAR_STRATEGIES = "all"  # every shipped strategy a planar 3R (one degree of redundancy) can use


def _planar(tmp_path: Path, name: str = "share") -> Path:
    """The shipped planar 3R campaign scenario with its own copy of the model (a model file
    no other test has compiled in this process: the arm's caches start empty)."""
    model = tmp_path / f"{name}.xml"
    shutil.copy(MODELS / "planar3r.xml", model)
    text = (SCENARIOS / "campaign_planar3r.toml").read_text()
    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml")
    text = text.replace(Path(sc.model.path).as_posix(), model.as_posix())
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    assert load_scenario(p).model_path == model
    return p


def _comparable(row: dict[str, Any]) -> dict[str, str]:
    """A row's fields by ``repr`` (bit-exact floats), the machine's timings left out."""
    return {k: repr(v) for k, v in row.items() if k not in TIMING_COLUMNS}


def _shared_rows(path: str, cells: list[Any]) -> dict[str, dict[str, str]]:
    rows: dict[str, dict[str, str]] = {}
    execute_local(path, cells, 1, lambda r: rows.__setitem__(r["cell_id"], _comparable(r)))
    return rows


def _count_resumes(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """Count the runs that go on from a checkpoint and those from the start."""
    counts: Counter[str] = Counter()
    plain = Simulation.run

    def run(self: Simulation, *args: Any, **kw: Any) -> Any:
        counts["resumed" if kw.get("resume") is not None else "from start"] += 1
        return plain(self, *args, **kw)

    monkeypatch.setattr(Simulation, "run", run)
    seeds = simulation_module.seed_motions

    def seed_motions(sc: Any, q0: Any, strategies: Any) -> Any:  # ft-plan's seed lanes: one run per strategy
        counts["seed runs"] += len(strategies)
        return seeds(sc, q0, strategies)

    monkeypatch.setattr(simulation_module, "seed_motions", seed_motions)
    return counts


def test_shared_cells_give_the_rows_of_fresh_cells(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every planar strategy, locked and free failures, a task variant: the rows of the
    shared execution equal, field by field, those of each cell run alone."""
    plan = resolve_campaign(_planar(tmp_path), strategies=PLANAR_STRATEGIES, times="1", tasks=1, modes="locked,free",
                            out_dir=tmp_path / "out", quiet=True)
    path = str(plan.scenario_path)
    counts = _count_resumes(monkeypatch)
    shared = _shared_rows(path, plan.cells)
    groups = {prefix_key(c) for c in plan.cells}
    # each group's first cell runs from the start; every other one goes on from a checkpoint
    seed_runs = counts.pop("seed runs", 0)  # the plan's seed lanes (none when the plan was cached)
    assert counts == {"from start": len(groups) + seed_runs, "resumed": len(plan.cells) - len(groups)}
    fresh = {c.cell_id: _comparable(run_cell(path, c, share=False)) for c in plan.cells}
    assert not any(r["error"] != "''" for r in fresh.values())
    assert shared == fresh


@pytest.mark.parametrize("start", ["local", "global"])
def test_shared_cells_from_a_start_search(tmp_path: Path, start: str) -> None:
    """Cells whose start is searched (once for all of them): the rows of fresh cells."""
    p = _planar(tmp_path)
    p.write_text(p.read_text() + "optimize_time = 0.5\noptimize_starts = 4\n")
    plan = resolve_campaign(p, strategies="relative-maximin", times="2", joints="j1,j2", starts=start,
                            out_dir=tmp_path / "out", quiet=True)
    path = str(plan.scenario_path)
    shared = _shared_rows(path, plan.cells)
    assert shared == {c.cell_id: _comparable(run_cell(path, c, share=False)) for c in plan.cells}


def test_shared_iiwa_cells_and_two_failures(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The iiwa with its floor, two joints failing together: shared rows equal fresh ones,
    in any order of the cells (cell-id order here, the groups interleaved)."""
    plan = resolve_campaign(SCENARIOS / "campaign_iiwa.toml", strategies="relative-maximin,pairwise-maximin", times="2",
                            failures=2, joints="j2,j4", out_dir=tmp_path / "out", quiet=True)
    path = str(plan.scenario_path)
    counts = _count_resumes(monkeypatch)
    shared = {c.cell_id: _comparable(run_cell(path, c)) for c in plan.cells}  # sorted by id, not sharing_order
    assert counts["resumed"] > 0
    assert shared == {c.cell_id: _comparable(run_cell(path, c, share=False)) for c in plan.cells}


def test_osqp_cells_are_not_resumed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A warm-started solver's step depends on the run's history: its cells run from the start."""
    p = _planar(tmp_path)
    p.write_text(p.read_text().replace('[controller]', '[controller]\nsolver = "osqp"'))
    assert load_scenario(p).controller.solver == "osqp"
    plan = resolve_campaign(p, strategies="relative-maximin", times="2", out_dir=tmp_path / "out", quiet=True)
    counts = _count_resumes(monkeypatch)
    _shared_rows(str(plan.scenario_path), plan.cells)
    assert counts == {"from start": len(plan.cells)}


def test_sharing_order_groups_cells_by_failure_time(tmp_path: Path) -> None:
    plan = resolve_campaign(_planar(tmp_path), strategies="min-norm,relative-maximin", times="3", tasks=2,
                            out_dir=tmp_path / "out", quiet=True)
    order = sharing_order(plan.cells)
    assert sorted(order) == plan.cells
    keys = [prefix_key(c) for c in order]
    assert len({k for i, k in enumerate(keys) if i == 0 or keys[i - 1] != k}) == len(set(keys))  # contiguous
    for k in set(keys):
        times = [c.time for c in order if prefix_key(c) == k]
        assert times[-1] is None and times[:-1] == sorted(times[:-1])  # by failure time, the no-failure cell last


def _checkpoint(sc_path: Path, at: float) -> tuple[RunCheckpoint, Simulation]:
    sim = build_simulation(load_scenario(sc_path))
    got: list[RunCheckpoint] = []
    sim.run(checkpoint_at=at, on_checkpoint=got.append)
    assert got and got[-1].time <= at < got[-1].time + sim.control_dt + 1e-9
    return got[-1], sim


def test_a_resumed_run_is_the_run_from_the_start(tmp_path: Path) -> None:
    """A run with a failure at 0.6 s resumed from a failure-free run's checkpoint at 0.6 s:
    the same trace, row by row, as the run simulated from its start."""
    base = _planar(tmp_path)
    cp, _ = _checkpoint(base, 0.6)
    failing = load_scenario(base).with_overrides(failures=[{"joint": "j2", "time": 0.6}])
    plain = build_simulation(failing)
    a = plain.run()
    resumed = build_simulation(failing)
    b = resumed.run(resume=cp)
    assert a.size == b.size and cp.step > 0
    for name in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.failures == b.failures and plain.controller.slack_solves == resumed.controller.slack_solves
    np.testing.assert_array_equal(plain.data.qpos, resumed.data.qpos)


def test_a_checkpoint_is_refused_where_it_does_not_apply(tmp_path: Path) -> None:
    base = _planar(tmp_path)
    cp, _ = _checkpoint(base, 0.6)
    sc = load_scenario(base)
    early = build_simulation(sc.with_overrides(failures=[{"joint": "j2", "time": 0.3}]))
    with pytest.raises(ValueError, match="failure of j2 at 0.3 s comes before the checkpoint"):
        early.run(resume=cp)
    other = build_simulation(sc.with_overrides(seed=5))  # another start configuration (seeded noise)
    assert not np.array_equal(other.q0, cp.q0)
    with pytest.raises(ValueError, match="another run"):
        other.run(resume=cp)


def test_setup_is_built_once_per_key_not_per_cell(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The arm's kinematics are built a fixed number of times whatever the number of cells,
    and the local start search runs once per (task variant, strategy, seed)."""
    built: Counter[str] = Counter()
    init = kinematics_module.ArmKinematics.__init__
    search = start_module.optimize_start

    def counting_init(self: Any, *a: Any, **kw: Any) -> None:
        built["kinematics"] += 1
        init(self, *a, **kw)

    def counting_search(*a: Any, **kw: Any) -> Any:
        built["start search"] += 1
        return search(*a, **kw)

    monkeypatch.setattr(kinematics_module.ArmKinematics, "__init__", counting_init)
    monkeypatch.setattr(start_module, "optimize_start", counting_search)
    counts = []
    for name, times in (("few", "1"), ("many", "4")):
        plan = resolve_campaign(_planar(tmp_path, name), strategies="min-norm,relative-maximin", times=times, tasks=2,
                                starts="local", out_dir=tmp_path / name, quiet=True)
        built.clear()
        _shared_rows(str(plan.scenario_path), plan.cells)
        counts.append((len(plan.cells), dict(built)))
    (few, a), (many, b) = counts
    assert many > 3 * few // 2
    # the scenario's arm for the task variants, and once more compiled with brakes
    assert a["kinematics"] == b["kinematics"] <= 2
    # one search per task variant and strategy (min-norm's returns at once: it climbs nothing)
    assert a["start search"] == b["start search"] == 4


def test_start_search_cache_follows_its_inputs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A cached start is the search's own result, and any input of the search makes a new one."""
    calls: list[float] = []
    search = start_module.optimize_start

    def counting_search(kin: Any, config: Any, vlim: Any, q: Any, seconds: float) -> Any:
        calls.append(seconds)
        return search(kin, config, vlim, q, seconds)

    monkeypatch.setattr(start_module, "optimize_start", counting_search)
    sc = load_scenario(_planar(tmp_path)).with_overrides(
        initial={"mode": "optimize", "optimize_search": "local", "q": [0.3, 1.2, -0.8], "optimize_time": 1.0})
    a = build_simulation(sc).q0
    assert build_simulation(sc).q0.tobytes() == a.tobytes() and len(calls) == 1
    fresh = search(*(lambda s: (s.kinematics, s.controller.config, s.controller.velocity_limits))(build_simulation(sc)),
                   np.array([0.3, 1.2, -0.8]), 1.0)
    np.testing.assert_array_equal(a, fresh)
    build_simulation(sc, strategy="relative-softmin")
    build_simulation(sc.with_overrides(initial={**sc.initial.model_dump(), "optimize_time": 0.5}))
    build_simulation(sc.with_overrides(initial={**sc.initial.model_dump(), "q": [0.2, 1.2, -0.8]}))
    build_simulation(sc.with_overrides(controller={**sc.controller.model_dump(), "gain": 0.5}))
    assert len(calls) == 5
