"""[model_error]: the controller's model off in link lengths and masses (ftcontrol.sim.model_error).

Truths used: a run with a zero error is the plain run bit for bit; the controller's forward
kinematics equals MuJoCo's own forward kinematics of the model recompiled (MjSpec) with the
link offsets scaled by the stated factors; with one fixed length factor f the end effector's
position about the base is scaled by f and the rotations are unchanged (a similarity of the
chain); with one fixed mass factor g the gravity torques are scaled by g (they are linear in
the masses)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import MODELS, SCENARIOS
from ftcontrol.errors import ScenarioError
from ftcontrol.sim.model_error import ModelErrorSection, controller_model
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation


def _scenario(**error: object):  # type: ignore[no-untyped-def]
    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml")
    sc = sc.with_overrides(path={**sc.path.model_dump(exclude_none=True), "duration": 1.0, "settle": 0.1},
                           failures=[{"joint": "j2", "time": 0.5}])
    return sc.with_overrides(model_error=error or None)


def _spec_model(scales, names_f: dict[str, float], f_site: float) -> mujoco.MjModel:  # type: ignore[no-untyped-def]
    """The iiwa recompiled by MuJoCo with its chain's body offsets, joint anchors and site
    offset scaled in the MJCF specification (independent of the code's array edits)."""
    spec = mujoco.MjSpec.from_file(str(MODELS / "kuka_iiwa14.xml"))
    for name, f in names_f.items():
        b = spec.body(name)
        b.pos = np.asarray(b.pos) * f
        for j in b.joints:
            j.pos = np.asarray(j.pos) * f
    s = spec.site("ee")
    s.pos = np.asarray(s.pos) * f_site
    return spec.compile()


def _random_q(kin, rng):  # type: ignore[no-untyped-def]
    lo, hi = kin.range[:, 0], kin.range[:, 1]
    return lo + (hi - lo) * rng.random(kin.n)


def test_zero_error_is_the_plain_run_bit_for_bit() -> None:
    plain = build_simulation(_scenario())
    zero = build_simulation(_scenario(length=0.0, mass=0.0, seed=3))
    assert zero.controller_model is None
    a, b = plain.run(), zero.run()
    for name in a.ARRAYS:
        assert np.array_equal(getattr(a, name)[: a.size], getattr(b, name)[: b.size], equal_nan=True), name


@pytest.mark.parametrize("seed", [0, 7])
def test_controller_kinematics_are_mujocos_of_the_perturbed_model(seed: int) -> None:
    sim = build_simulation(_scenario(length=0.05, mass=0.05, seed=seed))
    cm = sim.controller_model
    assert cm is not None
    m, kin, sc = sim.model, sim.kinematics, cm.scales
    names = {m.body(int(b)).name: float(f) for b, f in zip(sc.links, sc.f)}
    assert set(names) == {f"link{i}" for i in range(1, 8)}
    assert np.std(np.r_[sc.f, sc.f_site] - 1.0) == pytest.approx(0.05, rel=0.6)  # 8 draws of std 0.05
    ref = _spec_model(sc, names, sc.f_site)
    rd = mujoco.MjData(ref)
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    for _ in range(5):
        q = _random_q(kin, rng)
        d.qpos[kin.qpos_ids] = q
        rd.qpos[:] = d.qpos
        mujoco.mj_kinematics(ref, rd)
        cd = cm.kinematic_data(d)
        sid = kin.site_id
        np.testing.assert_allclose(cd.site_xpos[sid], rd.site_xpos[ref.site("ee").id], atol=1e-12)
        np.testing.assert_allclose(cd.site_xmat[sid], rd.site_xmat[ref.site("ee").id], atol=1e-12)
        mujoco.mj_kinematics(m, d)
        off = np.linalg.norm(cd.site_xpos[sid] - d.site_xpos[sid])
        assert 1e-4 < off < 0.2  # the wrong model puts the end effector elsewhere, by mm to cm


def test_fixed_length_factor_scales_the_arm_about_its_base() -> None:
    f = 1.03
    sim = build_simulation(_scenario(length=f - 1.0, distribution="fixed"))
    cm, m, kin = sim.controller_model, sim.model, sim.kinematics
    assert cm is not None
    d = mujoco.MjData(m)
    base = int(m.body_parentid[m.jnt_bodyid[kin.joint_ids[0]]])
    rng = np.random.default_rng(1)
    for _ in range(5):
        d.qpos[kin.qpos_ids] = _random_q(kin, rng)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        cd = cm.kinematic_data(d)
        o = d.xpos[base]
        np.testing.assert_allclose(cd.site_xpos[kin.site_id] - o, f * (d.site_xpos[kin.site_id] - o), atol=1e-12)
        np.testing.assert_allclose(cd.site_xmat[kin.site_id], d.site_xmat[kin.site_id], atol=1e-12)
        J, Jc = kin.spatial_jacobian(d), cm.kinematics.spatial_jacobian(cd)
        np.testing.assert_allclose(Jc[:3], f * J[:3], atol=1e-12)  # linear rows scale, angular rows do not
        np.testing.assert_allclose(Jc[3:], J[3:], atol=1e-12)


def test_fixed_mass_factor_scales_the_gravity_torques() -> None:
    g = 0.9
    sim = build_simulation(_scenario(mass=g - 1.0, distribution="fixed"))
    cm, m, kin = sim.controller_model, sim.model, sim.kinematics
    assert cm is not None
    d = mujoco.MjData(m)
    d.qpos[kin.qpos_ids] = _random_q(kin, np.random.default_rng(2))
    mujoco.mj_forward(m, d)  # at rest: qfrc_bias is gravity alone
    cm.refresh_dynamics(d)
    np.testing.assert_allclose(cm.dyn_data.qfrc_bias[kin.dof_ids], g * d.qfrc_bias[kin.dof_ids], rtol=1e-10, atol=1e-12)
    assert abs(d.qfrc_bias[kin.dof_ids[1]]) > 1.0  # the shoulder carries the arm: a real torque


def test_measured_feedback_gives_the_controller_the_true_error() -> None:
    sim = build_simulation(_scenario(length=0.05, seed=2))
    cm, m, kin = sim.controller_model, sim.model, sim.kinematics
    assert cm is not None
    d = mujoco.MjData(m)
    d.qpos[kin.qpos_ids] = _random_q(kin, np.random.default_rng(3))
    mujoco.mj_kinematics(m, d)
    cd = cm.kinematic_data(d)
    target, tq = np.array([0.4, 0.1, 0.6]), np.array([0.0, 1.0, 0.0, 0.0])
    pos, quat = cm.controller_target(d, target, tq)
    sid = kin.site_id
    np.testing.assert_allclose(pos - cd.site_xpos[sid], target - d.site_xpos[sid], atol=1e-12)
    from ftcontrol.control.step import orientation_error

    def quat_of(xmat: np.ndarray) -> np.ndarray:
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, xmat)
        return q

    np.testing.assert_allclose(orientation_error(quat, quat_of(cd.site_xmat[sid])),
                               orientation_error(tq, quat_of(d.site_xmat[sid])), atol=1e-10)


def test_a_mismatched_controller_still_tracks_and_records_the_true_error() -> None:
    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml")  # the 4 s circle, no failure
    sim = build_simulation(sc.with_overrides(model_error={"length": 0.03, "mass": 0.05}))
    rec = sim.run()
    k = rec.size
    true = np.linalg.norm(rec.target_pos[:k] - rec.ee_pos[:k], axis=1)
    np.testing.assert_allclose(rec.pos_err[:k], true, atol=1e-12)
    assert float(np.max(true)) < sim.scenario.tolerance  # a 3 % model still follows the circle within 5 mm
    plain = build_simulation(sc).run()
    assert not np.array_equal(plain.q[:k], rec.q[:k])


@pytest.mark.parametrize("line, field", [
    ('length = "0.03"', "[model_error].length"),
    ("length = -0.03", "[model_error]"),
    ("length = 0.9", "[model_error].length"),
    ("mas = 0.05", "[model_error].mas"),
    ('distribution = "uniform"', "[model_error].distribution"),
])
def test_bad_tables_are_one_line_errors_naming_file_and_field(tmp_path: Path, line: str, field: str) -> None:
    text = (SCENARIOS / "campaign_iiwa.toml").read_text().replace('"../models/', f'"{MODELS.as_posix()}/')
    p = tmp_path / "bad.toml"
    p.write_text(text + f"\n[model_error]\n{line}\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "\n" not in msg and str(p) in msg and field in msg, msg


def test_no_error_builds_no_controller_model() -> None:
    assert controller_model(None, None, None) is None  # type: ignore[arg-type]
    assert controller_model(None, None, ModelErrorSection()) is None  # type: ignore[arg-type]
