"""Tests of :mod:`ftcontrol.core.kinematics`: Jacobians, analytic kinematic Hessians, tasks,
scaling and input errors.

The analytic Hessian ``ArmKinematics.evaluate(q).H`` is checked against
``ArmKinematics.hessian_fd`` and against central differences of ``mujoco.mj_jacSite``
computed here with our own MjData, on the Menagerie iiwa 14 and on inline MJCF models
covering a branched tree, slide joints before and after hinges, two joints in one body,
and non-axis-aligned joint axes and body orientations.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from ftcontrol.errors import DimensionError, InputError, JointError, ModelError
from ftcontrol.core.kinematics import ArmKinematics, Task, load_model
from ftcontrol.core.measures import fault_tolerance
from conftest import MENAGERIE_IIWA, ROOT

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- inline models
BRANCHED = """
<mujoco model="branched">
  <worldbody>
    <body name="box" pos="2 0 0.5"><freejoint name="box_free"/><geom type="box" size="0.1 0.1 0.1"/></body>
    <body name="base" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
      <body name="upper" pos="0 0 0.3" euler="0.2 0 0">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"/>
        <body name="hand" pos="0.4 0 0">
          <joint name="j3" type="hinge" axis="1 1 0" pos="0.05 0 0"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
          <body name="tip" pos="0.3 0.05 0">
            <joint name="j4" type="hinge" axis="0 0 1"/>
            <geom type="sphere" size="0.02"/>
            <site name="ee" pos="0.1 0.02 -0.03"/>
          </body>
        </body>
        <body name="finger" pos="0.2 0.1 0">
          <joint name="f1" type="hinge" axis="0 0 1"/>
          <joint name="fs" type="slide" axis="1 0 0"/>
          <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
          <body name="finger2" pos="0.1 0 0">
            <joint name="f2" type="hinge" axis="0 1 0"/>
            <geom type="sphere" size="0.01"/>
            <site name="fingertip" pos="0.05 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

SLIDES = """
<mujoco model="slides">
  <worldbody>
    <body name="carriage">
      <joint name="s1" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.05"/>
      <body name="link1" pos="0.1 0 0.1">
        <joint name="h1" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="ext" pos="0.3 0 0" quat="0.9 0.1 0.3 0.2">
          <joint name="s2" type="slide" axis="0.3 0.5 0.8"/>
          <geom type="box" size="0.05 0.02 0.02"/>
          <body name="link2" pos="0.1 0 0">
            <joint name="h2" type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02"/>
            <body name="link3" pos="0.25 0 0">
              <joint name="h3" type="hinge" axis="1 0 0.4"/>
              <joint name="s3" type="slide" axis="0 0 1"/>
              <geom type="sphere" size="0.02"/>
              <site name="ee" pos="0.1 0.05 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

TWO_IN_ONE = """
<mujoco model="two_in_one">
  <worldbody>
    <body name="shoulder" pos="0 0 0.2">
      <joint name="a" type="hinge" axis="0 0 1"/>
      <joint name="b" type="hinge" axis="0 1 0" pos="0 0 0.05"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"/>
      <body name="elbow" pos="0.4 0 0">
        <joint name="c" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="wrist" pos="0.3 0 0">
          <joint name="d" type="hinge" axis="1 0 0"/>
          <joint name="e" type="hinge" axis="0 1 0"/>
          <joint name="f" type="hinge" axis="0 0 1"/>
          <geom type="sphere" size="0.03"/>
          <site name="ee" pos="0.08 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

SKEWED = """
<mujoco model="skewed">
  <worldbody>
    <body name="b0" pos="0.1 -0.2 0.3" quat="0.8 0.2 -0.4 0.4">
      <joint name="q0" type="hinge" axis="0.2 -0.7 0.4" pos="0.01 0.02 0.03"/>
      <geom type="sphere" size="0.05"/>
      <body name="b1" pos="0.2 0.1 0.05" euler="0.3 -0.5 1.1">
        <joint name="q1" type="hinge" axis="1 2 3"/>
        <geom type="sphere" size="0.05"/>
        <body name="b2" pos="0.25 -0.05 0.1" quat="0.5 0.5 -0.5 0.5">
          <joint name="q2" type="hinge" axis="-0.3 0.1 1" pos="0 0.03 0"/>
          <geom type="sphere" size="0.05"/>
          <body name="b3" pos="0.15 0.15 -0.05" euler="-0.7 0.2 0.4">
            <joint name="q3" type="hinge" axis="0.6 0.6 -0.2"/>
            <geom type="sphere" size="0.05"/>
            <body name="b4" pos="0.1 0 0.2" quat="0.3 -0.6 0.2 0.7">
              <joint name="q4" type="slide" axis="0.4 -0.2 0.9"/>
              <joint name="q5" type="hinge" axis="0 1 1"/>
              <geom type="sphere" size="0.05"/>
              <site name="ee" pos="0.05 -0.04 0.12" quat="0.7 0.1 0.7 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

PLANAR3R = """
<mujoco model="p3r">
  <worldbody>
    <body name="l1"><joint name="t1" axis="0 0 1"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
      <body name="l2" pos="1 0 0"><joint name="t2" axis="0 0 1"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
        <body name="l3" pos="1 0 0"><joint name="t3" axis="0 0 1"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
          <site name="ee" pos="1 0 0"/><site name="mid" pos="0.5 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

INLINE = {
    "branched": (BRANCHED, ("j1", "j2", "j3", "j4")),
    "slides": (SLIDES, ("s1", "h1", "s2", "h2", "h3", "s3")),
    "two_in_one": (TWO_IN_ONE, ("a", "b", "c", "d", "e", "f")),
    "skewed": (SKEWED, ("q0", "q1", "q2", "q3", "q4", "q5")),
}


def model_from(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


# --------------------------------------------------------------------------- own MuJoCo helpers
def own_jacobian(model: mujoco.MjModel, site: str, joints: tuple[str, ...], q: FloatArray) -> FloatArray:
    """Unscaled 6 x n ``[Jv; Jw]`` by ``mj_jacSite`` on a fresh MjData (qpos0 elsewhere)."""
    d = mujoco.MjData(model)
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    d.qpos[[model.jnt_qposadr[j] for j in jid]] = q
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, d, jacp, jacr, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site))
    cols = [model.jnt_dofadr[j] for j in jid]
    return np.vstack([jacp, jacr])[:, cols]


def geometric_jacobian(model: mujoco.MjModel, site: str, joints: tuple[str, ...], q: FloatArray) -> FloatArray:
    """6 x n Jacobian from joint axes and anchors: hinge ``[z x (p - a); z]``, slide ``[z; 0]``."""
    d = mujoco.MjData(model)
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    d.qpos[[model.jnt_qposadr[j] for j in jid]] = q
    mujoco.mj_kinematics(model, d)
    p = d.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)]
    cols = []
    for j in jid:
        z, a = d.xaxis[j], d.xanchor[j]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            cols.append(np.concatenate([np.cross(z, p - a), z]))
        else:
            cols.append(np.concatenate([z, np.zeros(3)]))
    return np.array(cols).T


def own_hessian_fd(
    model: mujoco.MjModel, site: str, joints: tuple[str, ...], q: FloatArray, h: float = 1e-6
) -> FloatArray:
    """``H6[k] = dJ6/dq_k`` (n, 6, n) by central differences of :func:`own_jacobian`."""
    n = q.size
    H = np.zeros((n, 6, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        H[k] = (own_jacobian(model, site, joints, q + e) - own_jacobian(model, site, joints, q - e)) / (2 * h)
    return H


def scaled(H6: FloatArray, task: Task, L: float) -> FloatArray:
    """Select task rows and divide the linear ones by L (works for J6 (6, n) or H6 (n, 6, n))."""
    rows = np.asarray(task.rows)
    sc = np.where(rows < 3, 1.0 / L, 1.0)
    if H6.ndim == 2:
        return H6[rows] * sc[:, None]
    return H6[:, rows, :] * sc[None, :, None]


# --------------------------------------------------------------------------- Hessian checks
def check_hessians(model: mujoco.MjModel, site: str, joints: tuple[str, ...], task: str, seed: int) -> None:
    arm = ArmKinematics(model, site, task)
    assert arm.joint_names == joints
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q = rng.uniform(-1.2, 1.2, size=arm.n)
        st = arm.evaluate(q)
        assert st.H is not None and st.H.shape == (arm.n, arm.m, arm.n)
        J6 = own_jacobian(model, site, joints, q)
        assert np.allclose(J6, geometric_jacobian(model, site, joints, q), atol=1e-12)
        assert np.allclose(st.J, scaled(J6, arm.task, arm.scale), atol=1e-12)
        H_own = scaled(own_hessian_fd(model, site, joints, q), arm.task, arm.scale)
        assert np.allclose(st.H, H_own, atol=1e-7), np.abs(st.H - H_own).max()
        assert np.allclose(st.H, arm.hessian_fd(q), atol=1e-7)
        assert np.allclose(arm.evaluate(q, method="fd").H, st.H, atol=1e-7)
        # symmetry of mixed partials of the linear part: d(Jv_c)/dq_k = d(Jv_k)/dq_c
        lin = list(arm.task.linear_rows)
        if lin:
            Hv = st.H[:, lin, :]
            assert np.allclose(Hv, np.transpose(Hv, (2, 1, 0)), atol=1e-10)


@pytest.mark.parametrize("task", ["pose", "position", "x,y,rz"])
@pytest.mark.parametrize("name", sorted(INLINE))
def test_hessian_inline_models(name: str, task: str) -> None:
    xml, joints = INLINE[name]
    check_hessians(model_from(xml), "ee", joints, task, seed=len(name) + len(task))


@pytest.mark.parametrize("task", ["pose", "position"])
def test_hessian_menagerie_iiwa(task: str) -> None:
    if not MENAGERIE_IIWA.is_file():
        pytest.skip(f"{MENAGERIE_IIWA} not present")
    model = load_model(MENAGERIE_IIWA)
    joints = tuple(f"joint{i}" for i in range(1, 8))
    check_hessians(model, "attachment_site", joints, task, seed=11)


def test_branched_tree_ignores_other_branch() -> None:
    model = model_from(BRANCHED)
    arm = ArmKinematics(model, "ee", "pose")
    assert arm.joint_names == ("j1", "j2", "j3", "j4")
    assert arm.n == 4
    # the finger branch: its own chain
    finger = ArmKinematics(model, "fingertip", "position")
    assert finger.joint_names == ("j1", "j2", "f1", "fs", "f2")
    # moving the finger joints does not change the arm's Jacobian
    q = np.array([0.3, -0.4, 0.8, 0.2])
    d = mujoco.MjData(model)
    d.qpos[[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in ("f1", "fs", "f2")]] = [
        1.0,
        0.1,
        -0.5,
    ]
    arm.set_q(d, q)
    assert np.allclose(arm.jacobian(d), arm.evaluate(q, hessian=False).J, atol=1e-12)
    with pytest.raises(JointError):
        ArmKinematics(model, "ee", "pose", joints=["f1"])
    sub = ArmKinematics(model, "ee", "position", joints=["j4", "j1", "j2"])
    assert sub.joint_names == ("j1", "j2", "j4")


# --------------------------------------------------------------------------- Task.parse
@pytest.mark.parametrize(
    ("spec", "name", "rows"),
    [
        ("pose", "pose", (0, 1, 2, 3, 4, 5)),
        ("POSE", "pose", (0, 1, 2, 3, 4, 5)),
        ("position", "position", (0, 1, 2)),
        ("planar-xy", "planar-xy", (0, 1)),
        ("x,y,rz", "rows", (0, 1, 5)),
        ("0,1,5", "rows", (0, 1, 5)),
        (" rz , x ", "rows", (0, 5)),
        ("x,y", "planar-xy", (0, 1)),
        ("0,1,2,3,4,5", "pose", (0, 1, 2, 3, 4, 5)),
        (["x", 2, "1"], "position", (0, 1, 2)),
    ],
)
def test_task_parse(spec: str | list[int | str], name: str, rows: tuple[int, ...]) -> None:
    t = Task.parse(spec)
    assert t.name == name and t.rows == rows
    assert t.m == len(rows)
    assert Task.parse(t) is t
    assert Task.parse(str(t)) == t


def test_task_rows_split() -> None:
    t = Task.parse("x,y,rz")
    assert t.linear_rows == (0, 1) and t.angular_rows == (2,)
    assert t.has_orientation and not Task.parse("position").has_orientation


@pytest.mark.parametrize("spec", ["foo", "x,x", "7", "-1", "", "x,q", "0,0", "pose,x"])
def test_task_parse_bad(spec: str) -> None:
    with pytest.raises(InputError):
        Task.parse(spec)


# --------------------------------------------------------------------------- scaling
@pytest.mark.parametrize("L", [0.25, 0.8, 3.0])
def test_scaling(L: float) -> None:
    model = model_from(TWO_IN_ONE)
    base = ArmKinematics(model, "ee", "pose", scale=1.0)
    arm = ArmKinematics(model, "ee", "pose", scale=L)
    assert arm.scale == L
    q = np.array([0.3, -0.5, 1.1, 0.4, -0.7, 0.2])
    s1, sL = base.evaluate(q), arm.evaluate(q)
    assert s1.H is not None and sL.H is not None
    assert np.allclose(sL.J[:3], s1.J[:3] / L) and np.allclose(sL.J[3:], s1.J[3:])
    assert np.allclose(sL.H[:, :3], s1.H[:, :3] / L) and np.allclose(sL.H[:, 3:], s1.H[:, 3:])
    f1, fL = fault_tolerance(s1.J), fault_tolerance(sL.J)
    assert np.allclose(fL.r, f1.r, atol=1e-10)
    assert fL.w == pytest.approx(f1.w * L**-3, rel=1e-10)


def test_default_scale_is_reach() -> None:
    arm = ArmKinematics(model_from(PLANAR3R), "ee", "planar-xy")
    assert arm.reach == pytest.approx(3.0)
    assert arm.scale == pytest.approx(3.0)
    assert ArmKinematics(model_from(PLANAR3R), "mid", "planar-xy").reach == pytest.approx(2.5)
    q = np.array([0.2, 0.5, -0.3])
    J = arm.evaluate(q, hessian=False).J
    a = np.cumsum(q)
    Jt = np.array(
        [
            [-np.sin(a).sum(), -np.sin(a[1:]).sum(), -np.sin(a[2])],
            [np.cos(a).sum(), np.cos(a[1:]).sum(), np.cos(a[2])],
        ]
    )
    assert np.allclose(J, Jt / 3.0, atol=1e-12)
    with pytest.raises(InputError):
        ArmKinematics(model_from(PLANAR3R), "ee", "planar-xy", scale=-1.0)
    with pytest.raises(InputError):
        ArmKinematics(model_from(PLANAR3R), "ee", "planar-xy", scale=float("nan"))


def test_project_planar3r_reach() -> None:
    p = ROOT / "models" / "planar3r.xml"
    if not p.is_file():
        pytest.skip("models/planar3r.xml not present")
    arm = ArmKinematics(load_model(p), "ee", "planar-xy")
    assert arm.reach == pytest.approx(3.0)
    pos, _ = arm.forward(np.zeros(3))
    assert np.allclose(pos[:2], [3.0, 0.0])


# --------------------------------------------------------------------------- errors
def test_unknown_site_lists_sites() -> None:
    model = model_from(PLANAR3R)
    with pytest.raises(ModelError) as exc:
        ArmKinematics(model, "nope", "planar-xy")
    msg = str(exc.value)
    assert "nope" in msg and "ee" in msg and "mid" in msg


def test_check_q() -> None:
    arm = ArmKinematics(model_from(PLANAR3R), "ee", "planar-xy")
    with pytest.raises(DimensionError):
        arm.check_q([0.0, 1.0])
    with pytest.raises(DimensionError):
        arm.evaluate(np.zeros(4))
    with pytest.raises(DimensionError):
        arm.check_q([0.0, math.nan, 1.0])
    assert np.array_equal(arm.check_q([[0.0, 1.0, 2.0]]), [0.0, 1.0, 2.0])
    with pytest.raises(InputError):
        arm.evaluate(np.zeros(3), method="bogus")  # type: ignore[arg-type]


def test_load_model_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelError):
        load_model(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='nonsense'/></body></worldbody></mujoco>")
    with pytest.raises(ModelError) as exc:
        load_model(bad)
    assert "\n" not in str(exc.value)
