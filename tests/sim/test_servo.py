"""The compiled servo substep equals its numpy reference bit for bit, alone (random states,
every actuator kind, the anti-windup and range clips binding) and inside whole runs (a
planar 3R driven by a position servo, a velocity servo and a motor, with a locked and a
free-swinging failure). The path memo returns the path's own samples."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from conftest import PLANAR3R, SCENARIOS
from ftcontrol.core import fast
from ftcontrol.sim.path_cache import MAX_PATHS, memo_path
from ftcontrol.sim.physics import MAX_REFERENCE_LEAD, _compile_with_brakes
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.servo import ServoBuffers, servo_substep, servo_substep_reference
from ftcontrol.sim.simulation import build_simulation

pytestmark = pytest.mark.skipif(not fast.AVAILABLE, reason="numba is not installed")

FloatArray = NDArray[np.float64]

TRACE_FIELDS = ("t q qdot_cmd ee_pos ee_quat target_pos target_quat pos_err ori_err r w w_reduced min_r "
                "working locked slack at_limit").split()


def _buffers(rng: np.random.Generator, n: int) -> ServoBuffers:
    """Random arm of ``n`` joints inside a larger model (shuffled qpos/dof/actuator ids)."""
    nq = n + 3
    kind = rng.integers(0, 3, n)
    lo = rng.uniform(-2.0, -0.5, n)
    rng_range = np.stack([lo, lo + rng.uniform(0.2, 3.0, n)], axis=1)
    return ServoBuffers(
        qpos=rng.uniform(-2.5, 2.5, nq), qvel=rng.normal(size=nq), ctrl=rng.normal(size=n + 2),
        qfrc_applied=rng.normal(size=nq), qfrc_bias=rng.normal(size=nq),
        qpos_ids=rng.permutation(nq)[:n], dof_ids=rng.permutation(nq)[:n],
        lo=rng_range[:, 0].copy(), hi=rng_range[:, 1].copy(), kind=kind, act_ids=rng.permutation(n + 2)[:n],
        ff=np.where(kind == 0, rng.uniform(0.0, 0.05, n), 0.0),
    )


def _copy(b: ServoBuffers) -> ServoBuffers:
    return ServoBuffers(**{k: np.array(getattr(b, k)) for k in b.__dataclass_fields__})


@pytest.mark.parametrize("seed", range(40))
def test_kernel_equals_reference_on_random_states(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    b = _buffers(rng, n)
    prev, accel = rng.normal(scale=2.0, size=n), rng.normal(scale=50.0, size=n)
    q_ref = b.qpos[b.qpos_ids] + rng.normal(scale=0.2, size=n)  # some beyond the lead, some beyond the range
    tau, powered = rng.normal(size=n), rng.integers(0, 2, n).astype(float)
    s, h, kp, kd = int(rng.integers(0, 10)), float(rng.uniform(1e-4, 5e-3)), 1000.0, 50.0
    a, c = _copy(b), _copy(b)
    qa, qc = q_ref.copy(), q_ref.copy()
    servo_substep(a, s, h, prev, accel, qa, MAX_REFERENCE_LEAD, kp, kd, tau, powered)
    servo_substep_reference(c, s, h, prev, accel, qc, MAX_REFERENCE_LEAD, kp, kd, tau, powered)
    assert qa.tobytes() == qc.tobytes()
    for name in ("ctrl", "qfrc_applied"):
        assert getattr(a, name).tobytes() == getattr(c, name).tobytes(), name
    # the reference that drives the force (the clipped start-of-substep one, x) is within the
    # lead of the measured joint and inside the range; the stored one is x advanced by v_end h
    qm = b.qpos[b.qpos_ids]
    v_end = prev + accel * ((s + 1) * h)
    x = np.minimum(np.maximum(np.minimum(np.maximum(q_ref, qm - MAX_REFERENCE_LEAD), qm + MAX_REFERENCE_LEAD), b.lo), b.hi)
    assert np.all(x <= np.maximum(qm + MAX_REFERENCE_LEAD, b.lo)) and np.all(x >= b.lo) and np.all(x <= b.hi)
    np.testing.assert_array_equal(qa, x + v_end * h)
    pos = np.flatnonzero(b.kind == 0)
    np.testing.assert_allclose(a.ctrl[b.act_ids[pos]], x[pos] + b.ff[pos] * v_end[pos], rtol=0, atol=1e-15)


_MIXED_MODEL = PLANAR3R.read_text().replace(
    '<position name="a2" joint="j2" kp="30000" kv="363.7" ctrllimited="true" ctrlrange="-2.9670597 2.9670597" '
    'forcelimited="true" forcerange="-500 500"/>',
    '<velocity name="a2" joint="j2" kv="3000" forcelimited="true" forcerange="-500 500"/>',
).replace(
    '<position name="a3" joint="j3" kp="20000" kv="140.1" ctrllimited="true" ctrlrange="-2.9670597 2.9670597" '
    'forcelimited="true" forcerange="-250 250"/>',
    '<motor name="a3" joint="j3" forcelimited="true" forcerange="-250 250"/>',
).replace('ctrl="0 1.570796 -1.570796"', "")


def _mixed_scenario(tmp_path: Path, mode: str) -> Path:
    model = tmp_path / "mixed3r.xml"
    model.write_text(_MIXED_MODEL)
    sc = tmp_path / f"mixed_{mode}.toml"
    sc.write_text(f"""
name = "mixed"
[model]
path = "{model.as_posix()}"
site = "ee"
task = "planar-xy"
[path]
type = "line"
duration = 1.0
offset = [-0.1, 0.1, 0.0]
settle = 0.2
[initial]
mode = "q"
q = [0.0, 1.5, -1.0]
[[failures]]
joint = "j2"
time = 0.503
mode = "{mode}"
detection_delay = 0.05
""")
    return sc


def _trace_bytes(path: Path, kernel: bool) -> dict[str, bytes]:
    sim = build_simulation(load_scenario(path))
    sim.servo_kernel = kernel
    rec = sim.run().trim()
    return {f: getattr(rec, f).tobytes() for f in TRACE_FIELDS} | {"qpos": sim.data.qpos.tobytes()}


def test_mixed_actuators_are_what_the_servo_sees(tmp_path: Path) -> None:
    sim = build_simulation(load_scenario(_mixed_scenario(tmp_path, "locked")))
    assert sim.actuation.kind.tolist() == [0, 1, 2]


@pytest.mark.parametrize("mode", ["locked", "free"])
def test_run_with_kernel_equals_run_with_reference(tmp_path: Path, mode: str) -> None:
    p = _mixed_scenario(tmp_path, mode)
    fast_run, ref_run = _trace_bytes(p, True), _trace_bytes(p, False)
    assert fast_run == ref_run


@pytest.mark.parametrize("name", ["campaign_iiwa.toml", "iiwa_pose_circle.toml", "panda_line_waypoints.toml"])
def test_shipped_run_with_kernel_equals_reference(name: str) -> None:
    assert _trace_bytes(SCENARIOS / name, True) == _trace_bytes(SCENARIOS / name, False)


def test_path_memo_returns_the_paths_own_samples() -> None:
    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml")
    p0, q0 = np.array([0.5, 0.1, 0.6]), np.array([0.0, 1.0, 0.0, 0.0])
    memo = memo_path(sc.path, p0, q0)
    plain = sc.path.build(p0, q0)
    rng = np.random.default_rng(3)
    for t in np.concatenate([rng.uniform(-1.0, 6.0, 50), [0.0, 4.0]]):
        a, b = memo.sample(float(t)), plain.sample(float(t))
        assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b))
        assert memo.sample(float(t)) is a  # computed once
    assert memo.positions(50).tobytes() == plain.positions(50).tobytes()
    assert memo_path(sc.path, p0.copy(), q0.copy()) is memo  # same spec and start pose: shared
    assert memo_path(sc.path, p0 + 1e-12, q0) is not memo  # another start pose: another path
    other = sc.with_overrides(path={**sc.path.model_dump(), "radius": 0.05}).path
    assert memo_path(other, p0, q0) is not memo


def test_path_memo_is_bounded() -> None:
    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml")
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    first = memo_path(sc.path, np.array([0.5, 0.0, 0.5]), q0)
    for k in range(MAX_PATHS + 1):
        memo_path(sc.path, np.array([0.5, 0.0, 0.5 + 1e-3 * (k + 1)]), q0)
    assert memo_path(sc.path, np.array([0.5, 0.0, 0.5]), q0) is not first  # the oldest was dropped


def test_cached_arm_is_a_private_copy_and_follows_the_file(tmp_path: Path) -> None:
    """Two simulations of one model file share its compilation but not its model: a brake
    engaged (``eq_data``) or an actuator released in one is not in the next; an edited
    file is compiled again."""
    p = _mixed_scenario(tmp_path, "free")
    a = build_simulation(load_scenario(p))
    a.run()
    assert a.model.actuator_gainprm[a.actuation.act_ids[1]].any() == False  # noqa: E712  released by the free failure
    b = build_simulation(load_scenario(p))
    assert b.model is not a.model and b.model.actuator_gainprm[b.actuation.act_ids[1], 0] != 0.0
    fresh = _compile_with_brakes(tmp_path / "mixed3r.xml", b.kinematics.joint_names, float(b.model.opt.timestep))
    assert not np.array_equal(a.model.eq_data, fresh.eq_data)  # a's brake engaged at the failure
    assert np.array_equal(b.model.eq_data, fresh.eq_data) and not b.data.eq_active.any()
    model = tmp_path / "mixed3r.xml"
    model.write_text(model.read_text().replace('kv="3000"', 'kv="2000"'))
    c = build_simulation(load_scenario(p))
    assert c.model.actuator_gainprm[c.actuation.act_ids[1], 0] == 2000.0


def _drive(sim: Any, commands: list[FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Drive ``sim``'s arm from rest through the servo alone, one control period per command
    (the ramp, its feed-forward ``M a`` and the substeps as the simulation runs them); returns
    the joint positions, velocities and the servo's reference after every substep."""
    m, d, kin, act = sim.model, sim.data, sim.kinematics, sim.actuation
    buf = ServoBuffers.of(d, kin.qpos_ids, kin.dof_ids, kin.range, act.kind, act.act_ids, act.ff)
    h, dofs, substeps = float(m.opt.timestep), kin.dof_ids, sim.substeps
    mujoco.mj_forward(m, d)
    q_ref, prev = d.qpos[kin.qpos_ids].copy(), np.zeros(len(dofs))
    powered, qacc, tau = np.ones(len(dofs)), np.zeros(m.nv), np.zeros(m.nv)
    qs, vs, refs = [], [], []
    for cmd in commands:
        accel = (cmd - prev) / (substeps * h)
        qacc[dofs] = accel
        mujoco.mj_mulM(m, d, tau, qacc)
        for s in range(substeps):
            servo_substep(buf, s, h, prev, accel, q_ref, MAX_REFERENCE_LEAD, act.kp, act.kd, tau[dofs], powered)
            mujoco.mj_step(m, d)
            qs.append(d.qpos[kin.qpos_ids].copy())
            vs.append(d.qvel[dofs].copy())
            refs.append(q_ref.copy())
        prev = cmd
    return np.array(qs), np.array(vs), np.array(refs)


@pytest.mark.parametrize("arm", ["position servos", "position, velocity servo, motor"])
def test_a_constant_commanded_velocity_is_tracked_without_lead_or_overshoot(tmp_path: Path, arm: str) -> None:
    """From rest, command a constant joint velocity ``c`` (ramped in over the first control
    period) for 20 periods. After every substep the joint is where the servo's reference says
    it is, to a tenth of a substep's motion ``|c| h`` (the old servo ran a whole ``c h`` ahead);
    its speed never exceeds ``|c|`` by more than 1e-3 (the old servo overshot by up to 12 %) and, in
    the last ten periods, equals ``c`` to 1e-3. What remains is what the servo does not
    compensate, the model's joint damping ``d = 0.1`` N m s/rad: a steady position error
    ``d c / kp`` (2.5e-7 rad on a position servo, 5e-6 rad on the motor with kp = 1000) and,
    on the velocity servo, a speed short by ``d / kv`` = 3e-5."""
    path = SCENARIOS / "planar3r_hold.toml" if arm == "position servos" else _mixed_scenario(tmp_path, "locked")
    sim = build_simulation(load_scenario(path))
    c = np.array([0.03, -0.02, 0.05])
    qs, vs, refs = _drive(sim, [c] * 20)
    h, settled = float(sim.model.opt.timestep), 10 * sim.substeps
    assert np.all(np.abs(qs - refs) <= 0.1 * np.abs(c) * h)  # no lead
    assert np.all(np.abs(vs) <= np.abs(c) * (1 + 1e-3))  # no overshoot
    np.testing.assert_allclose(vs[settled:], np.broadcast_to(c, vs[settled:].shape), rtol=1e-3, atol=0)
