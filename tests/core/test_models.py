"""Tests of the MJCF models shipped in models/*.xml.

The kinematic truths (planar forward kinematics, the Panda's modified DH chain) are computed
here independently with numpy, not with ftcontrol code.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import ROOT, mod_dh

MODELS = ROOT / "models"
MODEL_FILES = sorted(MODELS.glob("*.xml"))
MENAGERIE_IIWA = ROOT / ".." / "shared" / "menagerie" / "kuka_iiwa_14" / "iiwa14.xml"

SPATIAL = {"kuka_iiwa14.xml", "franka_panda.xml"}


def load(name: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_path(str(MODELS / name))
    return model, mujoco.MjData(model)


def ee_pose(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()


def random_q(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    lo, hi = model.jnt_range.T
    return rng.uniform(lo, hi)


def test_expected_models_exist() -> None:
    names = {p.name for p in MODEL_FILES}
    assert {"planar3r.xml", "planar4r.xml", "kuka_iiwa14.xml", "franka_panda.xml"} <= names


def test_models_tested_here_are_the_shipped_ones() -> None:
    from ftcontrol.resources import model_dir, shipped_models

    assert model_dir() == MODELS
    assert shipped_models() == [p.name for p in MODEL_FILES]


# --------------------------------------------------------------------------- common checks


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_model_structure(path: Path) -> None:
    model = mujoco.MjModel.from_xml_path(str(path))
    n = model.njnt
    assert n >= 2
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee") >= 0
    assert model.nq == model.nv == n
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    for i in range(n):
        assert model.joint(i).name == f"j{i + 1}"
        assert model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.jnt_limited[i]
        lo, hi = model.jnt_range[i]
        assert np.isfinite([lo, hi]).all() and lo < hi
        assert model.dof_armature[i] > 0
        assert model.dof_damping[i] > 0

    # one position actuator per joint, a_i -> j_i, ctrlrange = joint range, forcerange set
    assert model.nu == n
    for i in range(n):
        act = model.actuator(i)
        assert act.name == f"a{i + 1}"
        assert model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_trnid[i, 0] == i
        assert model.actuator_gainprm[i, 0] > 0  # kp
        assert model.actuator_biasprm[i, 1] == pytest.approx(-model.actuator_gainprm[i, 0])
        assert model.actuator_biasprm[i, 2] < 0  # kv
        assert model.actuator_ctrllimited[i]
        np.testing.assert_allclose(model.actuator_ctrlrange[i], model.jnt_range[i])
        assert model.actuator_forcelimited[i]
        flo, fhi = model.actuator_forcerange[i]
        assert flo < 0 < fhi and np.isfinite([flo, fhi]).all()

    # velocity limits
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "velocity_limits")
    assert cid >= 0
    assert model.numeric_size[cid] == n
    adr = model.numeric_adr[cid]
    vel = model.numeric_data[adr : adr + n]
    assert (vel > 0).all() and np.isfinite(vel).all()

    # inertials: every moving body positive mass, positive inertia, triangle inequality
    for b in range(1, model.nbody):
        if model.body_dofnum[b] == 0 and model.body_parentid[b] == 0:
            continue  # fixed base
        assert model.body_mass[b] > 0
        ixx, iyy, izz = model.body_inertia[b]
        assert min(ixx, iyy, izz) > 0
        assert ixx + iyy >= izz * (1 - 1e-9)
        assert iyy + izz >= ixx * (1 - 1e-9)
        assert izz + ixx >= iyy * (1 - 1e-9)
        # plausible: radius of gyration below ~2 m
        assert max(ixx, iyy, izz) / model.body_mass[b] < 4.0

    # home keyframe within the limits, ctrl = qpos
    kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    assert kid >= 0
    home = model.key_qpos[kid]
    lo, hi = model.jnt_range.T
    assert ((home > lo) & (home < hi)).all()
    np.testing.assert_allclose(model.key_ctrl[kid], home)


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_home_is_well_conditioned(path: Path) -> None:
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, model.site("ee").id)
    if path.name.startswith("planar"):
        jac = jacp[:2]
    else:
        # scale the linear rows by the reach
        jac = np.vstack([jacp / 1.3, jacr])
    s = np.linalg.svd(jac, compute_uv=False)
    assert s[-1] / s[0] > 0.05


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_hold_home_with_gravity_compensation(path: Path) -> None:
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    home = data.qpos.copy()
    drift = 0.0
    for _ in range(int(round(1.0 / model.opt.timestep))):
        data.qfrc_applied[:] = data.qfrc_bias
        data.ctrl[:] = home
        mujoco.mj_step(model, data)
        drift = max(drift, float(np.abs(data.qpos - home).max()))
    assert drift < 1e-3
    assert np.abs(data.qvel).max() < 1e-3
    assert data.ncon == 0  # nothing touches the floor at home


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_tracks_ramp_without_oscillation(path: Path) -> None:
    """The target moves at 0.5 rad/s on every joint: small lag, no growing error."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    lo, hi = model.jnt_range.T
    home = data.qpos.copy()
    sign = np.where(hi - home > home - lo, 1.0, -1.0)
    target = home.copy()
    lags = []
    for _ in range(250):
        target = target + sign * 0.5 * model.opt.timestep
        data.qfrc_applied[:] = data.qfrc_bias
        data.ctrl[:] = target
        mujoco.mj_step(model, data)
        lags.append(np.abs(target - data.qpos).max())
    assert max(lags) < 0.05
    assert np.isfinite(data.qpos).all()


# --------------------------------------------------------------------------- spatial


@pytest.mark.parametrize("name", sorted(SPATIAL))
def test_spatial_floor_and_collisions(name: str) -> None:
    model, _ = load(name)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert floor >= 0
    assert model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    assert model.geom_bodyid[floor] == 0
    np.testing.assert_allclose(model.geom_pos[floor], 0.0)
    assert model.nlight >= 1
    for g in range(model.ngeom):
        if g == floor:
            continue
        assert int(model.geom_type[g]) in {
            int(mujoco.mjtGeom.mjGEOM_CAPSULE),
            int(mujoco.mjtGeom.mjGEOM_CYLINDER),
            int(mujoco.mjtGeom.mjGEOM_BOX),
            int(mujoco.mjtGeom.mjGEOM_SPHERE),
        }
        # collides with the floor ...
        ct, ca = model.geom_contype[g], model.geom_conaffinity[g]
        fct, fca = model.geom_contype[floor], model.geom_conaffinity[floor]
        assert (ct & fca) or (fct & ca)
        # ... but with no other arm geom
        for h in range(g + 1, model.ngeom):
            if h == floor:
                continue
            assert not (ct & model.geom_conaffinity[h]) and not (model.geom_contype[h] & ca)


def test_iiwa_zero_configuration() -> None:
    model, data = load("kuka_iiwa14.xml")
    pos, rot = ee_pose(model, data, np.zeros(7))
    np.testing.assert_allclose(pos, [0, 0, 1.306], atol=1e-12)
    np.testing.assert_allclose(rot, np.eye(3), atol=1e-12)
    deg = math.pi / 180
    np.testing.assert_allclose(
        model.jnt_range[:, 1], np.array([170, 120, 170, 120, 170, 120, 175]) * deg, rtol=1e-6
    )
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], [320, 320, 176, 176, 110, 40, 40])
    adr = model.numeric_adr[model.numeric("velocity_limits").id]
    np.testing.assert_allclose(
        model.numeric_data[adr : adr + 7], np.array([85, 85, 100, 75, 130, 135, 135]) * deg, rtol=1e-6
    )
    assert 25 < model.body_mass.sum() < 35


def test_iiwa_matches_menagerie() -> None:
    if not MENAGERIE_IIWA.resolve().is_file():
        pytest.skip(f"menagerie model not found at {MENAGERIE_IIWA}")
    ours, d_ours = load("kuka_iiwa14.xml")
    ref = mujoco.MjModel.from_xml_path(str(MENAGERIE_IIWA.resolve()))
    d_ref = mujoco.MjData(ref)
    sid = mujoco.mj_name2id(ref, mujoco.mjtObj.mjOBJ_SITE, "attachment_site")
    assert ref.nq == 7

    def ref_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        for i in range(7):
            d_ref.qpos[ref.joint(f"joint{i + 1}").qposadr[0]] = q[i]
        mujoco.mj_kinematics(ref, d_ref)
        return d_ref.site_xpos[sid].copy(), d_ref.site_xmat[sid].reshape(3, 3).copy()

    # flange offset along the reference site's own axes, measured at q = 0
    p0, r0 = ee_pose(ours, d_ours, np.zeros(7))
    rp0, rr0 = ref_pose(np.zeros(7))
    offset = rr0.T @ (p0 - rp0)
    np.testing.assert_allclose(r0, rr0, atol=1e-9)  # same flange frame orientation

    rng = np.random.default_rng(1234)
    for _ in range(20):
        q = random_q(ours, rng)
        p, r = ee_pose(ours, d_ours, q)
        rp, rr = ref_pose(q)
        np.testing.assert_allclose(p, rp + rr @ offset, atol=1e-3)
        np.testing.assert_allclose(r, rr, atol=1e-6)


PANDA_A = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
PANDA_D = [0.333, 0, 0.316, 0, 0.384, 0, 0]
PANDA_ALPHA = [0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2]


def panda_fk(q: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    for i in range(7):
        t = t @ mod_dh(PANDA_A[i], PANDA_D[i], PANDA_ALPHA[i], q[i])
    return t @ mod_dh(0, 0.107, 0, 0)


def test_panda_matches_modified_dh() -> None:
    model, data = load("franka_panda.xml")
    rng = np.random.default_rng(7)
    for q in [np.zeros(7), model.key("home").qpos.copy(), *(random_q(model, rng) for _ in range(20))]:
        pos, rot = ee_pose(model, data, q)
        t = panda_fk(q)
        np.testing.assert_allclose(pos, t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(rot, t[:3, :3], atol=1e-9)
    pos0, _ = ee_pose(model, data, np.zeros(7))
    np.testing.assert_allclose(pos0, [0.088, 0, 0.926], atol=1e-12)


def test_panda_parameters() -> None:
    model, _ = load("franka_panda.xml")
    np.testing.assert_allclose(
        model.jnt_range,
        [[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
         [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]],
    )
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], [87] * 4 + [12] * 3)
    adr = model.numeric_adr[model.numeric("velocity_limits").id]
    np.testing.assert_allclose(model.numeric_data[adr : adr + 7], [2.175] * 4 + [2.61] * 3)
    assert 15 < model.body_mass.sum() < 21


# --------------------------------------------------------------------------- planar


@pytest.mark.parametrize("n", [3, 4])
def test_planar_forward_kinematics(n: int) -> None:
    model, data = load(f"planar{n}r.xml")
    assert model.nq == n
    pos, _ = ee_pose(model, data, np.zeros(n))
    np.testing.assert_allclose(pos, [n, 0, 0], atol=1e-12)
    rng = np.random.default_rng(n)
    for _ in range(30):
        q = random_q(model, rng)
        pos, _ = ee_pose(model, data, q)
        angles = np.cumsum(q)
        expected = np.array([np.cos(angles).sum(), np.sin(angles).sum(), 0.0])
        np.testing.assert_allclose(pos, expected, atol=1e-12)
    np.testing.assert_allclose(model.jnt_range[:, 1], math.radians(170), rtol=1e-6)
    assert model.jnt_range[1, 1] > 2 * math.pi / 3  # t2 = t3 = 2pi/3 reachable
    np.testing.assert_allclose(model.jnt_axis, np.tile([0, 0, 1.0], (n, 1)))


@pytest.mark.parametrize("n", [3, 4])
def test_planar_motion_stays_in_plane(n: int) -> None:
    model, data = load(f"planar{n}r.xml")
    assert (model.geom_contype == 0).all() and (model.geom_conaffinity == 0).all()
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    target = random_q(model, rng) * 0.5
    for _ in range(300):
        data.qfrc_applied[:] = data.qfrc_bias
        data.ctrl[:] = target
        mujoco.mj_step(model, data)
        assert np.abs(data.xpos[1:, 2]).max() < 1e-12
        assert abs(data.site_xpos[0, 2]) < 1e-12
    # gravity does not load the joints of a horizontal planar arm
    mujoco.mj_forward(model, data)
    data.qvel[:] = 0
    mujoco.mj_forward(model, data)
    assert np.abs(data.qfrc_bias).max() < 1e-9
