"""Tests of ftcontrol.io.dh: DH table reading and the DH -> MJCF builder.

The truth is the product of DH transforms written out independently here with numpy
(the textbook closed-form matrices), not ftcontrol.io.dh.dh_transform.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ftcontrol.io import dh, dh_mjcf
from ftcontrol.io.dh import DHRow, DHTable, dh_to_mjcf, read_dh_table, write_dh_model
from ftcontrol.errors import DHTableError, InputError, ModelError
from conftest import ROOT, mod_dh

DH_DIR = ROOT / "models" / "dh"


# --------------------------------------------------------------------------- independent truth


def std_dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha), closed form."""
    ct, stt, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -stt * ca, stt * sa, a * ct],
            [stt, ct * ca, -ct * sa, a * stt],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def chain(rows: list[DHRow], q: np.ndarray, modified: bool) -> np.ndarray:
    f = mod_dh if modified else std_dh
    t = np.eye(4)
    for row, qi in zip(rows, q, strict=True):
        t = t @ f(row.a, row.d, row.alpha, row.theta + qi)
    return t


def site_pose(xml: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, mujoco.MjModel]:
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    sid = model.site("ee").id
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy(), model


# --------------------------------------------------------------------------- builder vs truth

# MuJoCo's compiler treats a body/site offset below about 1e-6 (position, metres; or
# rotation) as "same frame" and ignores it, so the generated model is exact only for
# entries that are 0 or not tiny; see test_sub_micron_offsets_are_ignored_by_mujoco.
def _not_tiny(x: float) -> bool:
    return x == 0.0 or abs(x) >= 1e-5


lengths = st.one_of(st.just(0.0), st.floats(-1.0, 1.0, allow_nan=False).filter(_not_tiny))
angles = st.one_of(
    st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi]),
    st.floats(-math.pi, math.pi, allow_nan=False).filter(_not_tiny),
)
row_st = st.builds(DHRow, a=lengths, d=lengths, alpha=angles, theta=angles)
table_st = st.lists(row_st, min_size=2, max_size=7)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=table_st, modified=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_built_model_matches_dh_product(rows: list[DHRow], modified: bool, seed: int) -> None:
    xml = dh_to_mjcf(rows, modified=modified)
    n = len(rows)
    rng = np.random.default_rng(seed)
    # q = 0 reproduces the table's configuration
    for q in (np.zeros(n), rng.uniform(-math.pi, math.pi, n), rng.uniform(-math.pi, math.pi, n)):
        pos, rot, model = site_pose(xml, q)
        t = chain(rows, q, modified)
        np.testing.assert_allclose(pos, t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(rot, t[:3, :3], atol=1e-9)
    assert model.njnt == n and model.nu == n


@settings(max_examples=25, deadline=None)
@given(rows=table_st, modified=st.booleans())
def test_built_model_structure(rows: list[DHRow], modified: bool) -> None:
    xml = dh_to_mjcf(rows, modified=modified, name="test arm <x>")
    model = mujoco.MjModel.from_xml_string(xml)
    n = len(rows)
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for i in range(n):
        assert model.joint(i).name == f"j{i + 1}"
        assert model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.jnt_limited[i]
        np.testing.assert_allclose(model.jnt_range[i], [-math.pi, math.pi])
        np.testing.assert_allclose(model.jnt_axis[i], [0, 0, 1])
        assert model.dof_armature[i] > 0 and model.dof_damping[i] > 0
        assert model.actuator(i).name == f"a{i + 1}"
        assert model.actuator_trnid[i, 0] == i
        np.testing.assert_allclose(model.actuator_ctrlrange[i], model.jnt_range[i])
        assert model.actuator_forcelimited[i] and model.actuator_forcerange[i, 1] > 0
        assert model.actuator_gainprm[i, 0] > 0 and model.actuator_biasprm[i, 2] < 0
    for b in range(1, model.nbody):
        assert model.body_mass[b] >= 0.1 - 1e-12
        ixx, iyy, izz = model.body_inertia[b]
        assert min(ixx, iyy, izz) > 0
        assert ixx + iyy >= izz * (1 - 1e-9) and iyy + izz >= ixx * (1 - 1e-9)
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            assert model.geom_size[g, 1] > 0  # no zero-length capsules
    adr = model.numeric_adr[model.numeric("velocity_limits").id]
    assert model.numeric_size[model.numeric("velocity_limits").id] == n
    np.testing.assert_allclose(model.numeric_data[adr : adr + n], 2.0)
    np.testing.assert_allclose(model.key("home").qpos, 0.0)
    np.testing.assert_allclose(model.key("home").ctrl, 0.0)


def test_sub_micron_offsets_are_ignored_by_mujoco() -> None:
    """Documented limitation: offsets below ~1e-6 m are dropped by MuJoCo (error < 1e-6)."""
    rows = [DHRow(0, 0, 0, 0), DHRow(1e-8, 5e-7, 0, 0)]
    pos, _, _ = site_pose(dh_to_mjcf(rows), np.zeros(2))
    np.testing.assert_allclose(pos, chain(rows, np.zeros(2), False)[:3, 3], atol=1e-6)


def test_mass_proportional_to_length() -> None:
    rows = [DHRow(0, 0.5, 0, 0), DHRow(1.0, 0, 0, 0), DHRow(0, 0, 0, 0)]
    model = mujoco.MjModel.from_xml_string(dh_to_mjcf(rows))
    m = model.body_mass[1:]
    assert m[1] == pytest.approx(2 * m[0])
    assert m[2] == pytest.approx(0.1)


def test_dhtable_argument_uses_its_convention() -> None:
    rows = (DHRow(0.3, 0.2, 0.7, 0.1), DHRow(0.4, -0.1, -0.5, 0.2))
    q = np.array([0.3, -0.8])
    pos, rot, _ = site_pose(dh_to_mjcf(DHTable(rows, modified=True)), q)
    t = chain(list(rows), q, True)
    np.testing.assert_allclose(pos, t[:3, 3], atol=1e-9)
    np.testing.assert_allclose(rot, t[:3, :3], atol=1e-9)


def test_dh_forward_helper_matches_truth() -> None:
    rng = np.random.default_rng(3)
    rows = [DHRow(*rng.uniform(-1, 1, 4)) for _ in range(5)]
    for modified in (False, True):
        q = rng.uniform(-3, 3, 5)
        np.testing.assert_allclose(dh.dh_forward(rows, q, modified=modified), chain(rows, q, modified), atol=1e-12)


def test_builder_rejects_bad_rows() -> None:
    with pytest.raises(DHTableError, match="no rows"):
        dh_to_mjcf([])
    with pytest.raises(DHTableError, match="finite"):
        dh_to_mjcf([DHRow(0, math.nan, 0, 0), DHRow(0, 0, 0, 0)])
    with pytest.raises(ValueError):
        dh_to_mjcf([DHRow(0, 1, 0, 0)], link_radius=0)


def test_dh_rows_are_frozen() -> None:
    row = DHRow(1, 2, 3, 4)
    with pytest.raises(AttributeError):
        row.a = 5  # type: ignore[misc]


# --------------------------------------------------------------------------- shipped tables


def test_iiwa_table() -> None:
    rows = read_dh_table(DH_DIR / "kuka_iiwa14_dh.csv")
    assert len(rows) == 7
    np.testing.assert_allclose([r.d for r in rows], [0.36, 0, 0.42, 0, 0.40, 0, 0.126])
    xml = dh_to_mjcf(rows)
    pos, rot, _ = site_pose(xml, np.zeros(7))
    np.testing.assert_allclose(pos, [0, 0, 1.306], atol=1e-12)
    np.testing.assert_allclose(rot, np.eye(3), atol=1e-12)
    # agrees with the hand-written model (same axes and zero configuration)
    hand = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "kuka_iiwa14.xml"))
    hd = mujoco.MjData(hand)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(hand.jnt_range[:, 0], hand.jnt_range[:, 1])
        hd.qpos[:] = q
        mujoco.mj_kinematics(hand, hd)
        pos, rot, _ = site_pose(xml, q)
        np.testing.assert_allclose(pos, hd.site("ee").xpos, atol=1e-9)
        np.testing.assert_allclose(rot, hd.site("ee").xmat.reshape(3, 3), atol=1e-9)


def test_panda_table() -> None:
    rows = read_dh_table(DH_DIR / "franka_panda_mdh.csv")
    assert len(rows) == 7
    xml = dh_to_mjcf(rows, modified=True)
    # the site is at frame 7; the hand-written model's flange is 0.107 m further along z
    hand = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "franka_panda.xml"))
    hd = mujoco.MjData(hand)
    rng = np.random.default_rng(6)
    for _ in range(10):
        q = rng.uniform(hand.jnt_range[:, 0], hand.jnt_range[:, 1])
        hd.qpos[:] = q
        mujoco.mj_kinematics(hand, hd)
        pos, rot, _ = site_pose(xml, q)
        hrot = hd.site("ee").xmat.reshape(3, 3)
        np.testing.assert_allclose(rot, hrot, atol=1e-9)
        np.testing.assert_allclose(pos + 0.107 * rot[:, 2], hd.site("ee").xpos, atol=1e-9)


# --------------------------------------------------------------------------- reading tables


def write(tmp_path: Path, text: str, name: str = "table.csv") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_read_any_column_order_comments_blank_lines(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        "# a comment\n\n  # indented comment\nname, theta ,ALPHA,d,a\n"
        "shoulder,0.1,0.2,0.3,0.4\n\n# mid comment\nelbow,-1,-2,-3,-4e-1\n",
    )
    rows = read_dh_table(p)
    assert rows == [DHRow(a=0.4, d=0.3, alpha=0.2, theta=0.1), DHRow(a=-0.4, d=-3, alpha=-2, theta=-1)]
    assert read_dh_table(str(p)) == rows


def _expect_error(path: Path, *fragments: str) -> DHTableError:
    with pytest.raises(DHTableError) as info:
        read_dh_table(path)
    msg = str(info.value)
    assert str(path) in msg
    for frag in fragments:
        assert frag in msg, msg
    assert isinstance(info.value, InputError)
    assert info.value.source == str(path)
    return info.value


def test_missing_file(tmp_path: Path) -> None:
    _expect_error(tmp_path / "nope.csv", "not found")


def test_directory_is_not_a_table(tmp_path: Path) -> None:
    _expect_error(tmp_path, "cannot read")


@pytest.mark.parametrize(
    "text", ["", "\n\n# only comments\n", "a,d,alpha,theta\n", "a,d,alpha,theta\n# nothing\n\n"]
)
def test_no_rows(tmp_path: Path, text: str) -> None:
    _expect_error(write(tmp_path, text), "no")


@pytest.mark.parametrize("missing", ["a", "d", "alpha", "theta"])
def test_missing_column(tmp_path: Path, missing: str) -> None:
    cols = [c for c in ["a", "d", "alpha", "theta"] if c != missing]
    text = ",".join(cols) + "\n" + ",".join("0" for _ in cols) + "\n"
    err = _expect_error(write(tmp_path, text), f"missing column '{missing}'")
    assert err.field == "line 1"


def test_not_a_number(tmp_path: Path) -> None:
    p = write(tmp_path, "a,d,alpha,theta\n0,0.3,0,0\n\n0,0.2,pi/2,0\n")
    err = _expect_error(p, "line 4", "column 'alpha'", "'pi/2'", "not a number")
    assert err.field == "line 4, column 'alpha'"


@pytest.mark.parametrize("bad", ["nan", "inf", "-Infinity", "1e999"])
def test_not_finite(tmp_path: Path, bad: str) -> None:
    p = write(tmp_path, f"a,d,alpha,theta\n0,{bad},0,0\n")
    _expect_error(p, "line 2", "column 'd'", "finite")


@pytest.mark.parametrize(("row", "column"), [("1e308,0,0,0", "a"), ("0,-5e3,0,0", "d"), ("0,0,1e6,0", "alpha"), ("0,0,0,-1e20", "theta")])
def test_out_of_range(tmp_path: Path, row: str, column: str) -> None:
    """Huge entries are refused (they would overflow into NaN in the MJCF), naming the cell."""
    p = write(tmp_path, f"a,d,alpha,theta\n{row}\n0,0.1,0,0\n")
    _expect_error(p, "line 2", f"column '{column}'", "outside")


def test_missing_value(tmp_path: Path) -> None:
    p = write(tmp_path, "a,d,alpha,theta\n0,0.3,0\n")
    _expect_error(p, "line 2", "column 'theta'", "missing value")


# --------------------------------------------------------------------------- write_dh_model


def test_write_dh_model(tmp_path: Path) -> None:
    out = write_dh_model(DH_DIR / "franka_panda_mdh.csv", tmp_path / "panda_dh.xml", modified=True)
    assert out == tmp_path / "panda_dh.xml"
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.njnt == 7 and model.site("ee").id >= 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panda_dh.xml"]  # no temp files left


def test_write_dh_model_bad_table_leaves_no_file(tmp_path: Path) -> None:
    bad = write(tmp_path, "a,d,alpha\n0,1,0\n", name="bad.csv")
    out = tmp_path / "out.xml"
    with pytest.raises(DHTableError):
        write_dh_model(bad, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_write_dh_model_compile_failure_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(dh_mjcf, "dh_to_mjcf", lambda rows, **kw: "<mujoco><worldbody><oops/></worldbody></mujoco>")
    out = tmp_path / "out.xml"
    with pytest.raises(ModelError):
        write_dh_model(DH_DIR / "kuka_iiwa14_dh.csv", out)
    assert list(tmp_path.iterdir()) == []


def test_write_dh_model_write_failure_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(src: str, dst: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    out = tmp_path / "out.xml"
    with pytest.raises(ModelError, match="disk full"):
        write_dh_model(DH_DIR / "kuka_iiwa14_dh.csv", out)
    assert list(tmp_path.iterdir()) == []


def test_write_dh_model_keeps_existing_file_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "out.xml"
    out.write_text("previous", encoding="utf-8")
    bad = write(tmp_path, "a,d,alpha,theta\n0,x,0,0\n", name="bad.csv")
    with pytest.raises(DHTableError):
        write_dh_model(bad, out)
    assert out.read_text(encoding="utf-8") == "previous"


@pytest.mark.parametrize(("table", "modified"), [("kuka_iiwa14_dh.csv", False), ("franka_panda_mdh.csv", True)])
def test_built_model_holds_pose(table: str, modified: bool) -> None:
    model = mujoco.MjModel.from_xml_string(dh_to_mjcf(read_dh_table(DH_DIR / table), modified=modified))
    data = mujoco.MjData(model)
    q0 = np.array([0.3, 0.5, -0.2, -1.2, 0.4, 1.0, 0.1])
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    drift = 0.0
    for _ in range(500):
        data.qfrc_applied[:] = data.qfrc_bias
        data.ctrl[:] = q0
        mujoco.mj_step(model, data)
        drift = max(drift, float(np.abs(data.qpos - q0).max()))
    assert drift < 1e-3
