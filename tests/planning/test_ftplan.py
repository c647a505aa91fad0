"""Strategy ft-plan (ftcontrol.control.strategies.ftplan): its step against the projection
formula, its two back-ends equal with a bound plan and after a failure (when the step plan
holds the secondary's declared term), the simulation binding it to a cached plan that the
arm then follows."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import MODELS, write_planar3r_scenario

from ftcontrol.control import ControllerConfig, Epigraph, FaultTolerantController, Hook, make_strategy
from ftcontrol.control.strategies import PlannedNominal
from ftcontrol.core import fast
from ftcontrol.core.kinematics import ArmKinematics, load_model
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation


def _pair(q_star: np.ndarray, v_star: np.ndarray, secondary: str = "relative-maximin") -> list[FaultTolerantController]:
    model = load_model(MODELS / "kuka_iiwa14.xml")
    out = []
    for reference in (False, True):
        kin = ArmKinematics(model, "ee", "position")
        obj = PlannedNominal(make_strategy(secondary))
        obj.bind(lambda t: (q_star + 0.1 * t, v_star))
        cfg = ControllerConfig(strategy="ft-plan", floor_avoidance=False)
        out.append(FaultTolerantController(kin, cfg, np.full(kin.n, 3.0), objectives=[obj], reference=reference))
    return out


def _pose(kin: ArmKinematics, q: np.ndarray, t: float) -> tuple:
    d = mujoco.MjData(kin.model)
    d.qpos[:] = kin.model.qpos0
    kin.set_q(d, q)
    d.time = t
    pos, R = kin.site_pose(d)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    return d, pos, quat


def test_the_step_is_the_task_plus_the_projected_pull_onto_the_plan() -> None:
    """Holding the target (v = 0): qdot = P (qdot* + k (q* - q)), P = I - J^+ J (where no
    limit binds)."""
    rng = np.random.default_rng(3)
    q = np.array([0.2, 0.5, -0.3, -1.2, 0.4, 0.8, 0.1])
    q_star, v_star = q + rng.normal(0, 0.02, 7), rng.normal(0, 0.05, 7)
    ctrl = _pair(q_star, v_star)[1]
    kin = ctrl.kinematics
    d, pos, quat = _pose(kin, q, 0.0)
    out = ctrl.step(d, pos, quat, np.zeros(3), np.zeros(3))
    J = kin.evaluate(q, hessian=False).J
    P = np.eye(7) - np.linalg.pinv(J) @ J
    expected = P @ (v_star + ctrl.config.gain * (q_star - q))
    np.testing.assert_allclose(out.qdot, expected, atol=1e-7)


@pytest.mark.skipif(not fast.AVAILABLE, reason="numba not installed")
def test_backends_equal_with_a_plan_and_after_a_failure() -> None:
    rng = np.random.default_rng(5)
    q_star, v_star = rng.uniform(-1, 1, 7), rng.normal(0, 0.1, 7)
    fast_c, ref_c = _pair(q_star, v_star)
    assert fast_c.backend == "compiled" and ref_c.backend == "reference"
    assert [type(t.term) for t in fast_c.plan.terms] == [Hook]
    kin = fast_c.kinematics
    for k in range(16):
        d, pos, quat = _pose(kin, rng.uniform(-1.5, 1.5, 7), 0.25 * k)
        target, vel = pos + rng.normal(0, 0.003, 3), rng.normal(0, 0.01, 3)
        a = fast_c.step(d, target, quat, vel, np.zeros(3))
        b = ref_c.step(d, target, quat, vel, np.zeros(3))
        assert a.slack == b.slack
        assert float(np.abs(a.qdot - b.qdot).max()) <= 1e-7 * (1.0 + float(np.abs(b.qdot).max()))
        if k == 8:  # a failure: the step plan now holds relative-maximin's declared epigraph
            for c in (fast_c, ref_c):
                c.mark_locked(3)
                assert [t.term for t in c.plan.terms] == [Epigraph("r")]


def test_simulation_binds_a_cached_plan_and_follows_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = write_planar3r_scenario(tmp_path, duration=1.0)
    sc = load_scenario(path).with_overrides(controller={"strategy": "ft-plan"})
    sim = build_simulation(sc)
    assert sim.plan is not None and isinstance(sim.controller.strategy, PlannedNominal)
    assert build_simulation(sc).plan is sim.plan  # one plan per task and start in a process
    assert sim.controller.strategy.secondary.name == "relative-maximin"
    other = build_simulation(sc.with_overrides(controller={"strategy": "ft-plan", "ft_secondary": "min-norm"}))
    assert other.controller.strategy.secondary.name == "min-norm"
    rec = sim.run()
    n = rec.size
    planned = np.array([sim.plan.at(float(t))[0] for t in rec.t[:n]])
    assert float(np.abs(rec.q[:n] - planned).max()) < 0.02  # rad: the arm follows the plan in its null space
    assert float(rec.pos_err[:n].max()) < sc.path.tolerance


def test_plan_command_writes_plan_json(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from ftcontrol import cli

    path = write_planar3r_scenario(tmp_path, duration=1.0)
    out = tmp_path / "plan"
    assert cli.main(["plan", str(path), "--out", str(out), "--samples", "8", "--candidates", "4"]) == 0
    doc = json.loads((out / "plan.json").read_text())
    assert doc["joints"] == ["j1", "j2", "j3"] and len(doc["q"]) == len(doc["times"]) == 9
    assert 0 <= doc["nominal_score"] <= doc["score"] <= doc["locks"] == 3 * len(doc["lock_instants"])
    assert doc["planning_time"] > 0 and (out / ".ftcontrol-output").is_file()
    assert "single locks" in capsys.readouterr().out
    # a folder holding results is refused without --force (one line, nothing changed), replaced with it
    before = (out / "plan.json").read_bytes()
    assert cli.main(["plan", str(path), "--out", str(out), "--samples", "8"]) == 2
    assert "--out" in capsys.readouterr().err and (out / "plan.json").read_bytes() == before
    assert cli.main(["plan", str(path), "--out", str(out), "--samples", "8", "--candidates", "4", "--force"]) == 0
    assert cli.main(["plan", str(path), "--out", str(tmp_path / "bad"), "--samples", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "samples" in err[0] and not (tmp_path / "bad").exists()
