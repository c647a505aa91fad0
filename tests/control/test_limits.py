"""Limits return constraint rows that the controller adds up: checked against brute force
and physical invariants."""

from __future__ import annotations


import mujoco
import numpy as np
import pytest

from ftcontrol.control import FloorLimit, JointBoxLimit, LimitConstraint, WorkingJoints, combine_constraints
from ftcontrol.control.limits import Limit, arm_geoms
from ftcontrol.core import ArmKinematics, load_model
from ftcontrol.errors import InputError
from conftest import MODELS



def _kin(name: str, task: str = "position") -> ArmKinematics:
    return ArmKinematics(load_model(MODELS / name), "ee", task)


def test_combine_intersects_boxes_and_stacks_rows() -> None:
    rng = np.random.default_rng(0)
    a = LimitConstraint(lb=rng.uniform(-2, 0, 4), ub=rng.uniform(0, 2, 4))
    b = LimitConstraint(lb=rng.uniform(-2, 0, 4), ub=rng.uniform(0, 2, 4), G=rng.normal(size=(2, 4)), h=rng.normal(size=2))
    c = LimitConstraint(G=rng.normal(size=(3, 4)), h=rng.normal(size=3))
    lb, ub, G, h = combine_constraints([a, b, c], 4)
    assert np.array_equal(lb, np.maximum(a.lb, b.lb)) and np.array_equal(ub, np.minimum(a.ub, b.ub))
    assert G is not None and h is not None
    assert np.array_equal(G, np.vstack([b.G, c.G])) and np.array_equal(h, np.concatenate([b.h, c.h]))
    lb0, ub0, G0, h0 = combine_constraints([LimitConstraint()], 3)
    assert np.all(lb0 == -np.inf) and np.all(ub0 == np.inf) and G0 is None and h0 is None


@pytest.mark.parametrize("model", ["kuka_iiwa14.xml", "franka_panda.xml", "planar4r.xml"])
def test_joint_box_keeps_the_next_position_inside_the_range(model: str) -> None:
    """Any velocity inside the box keeps ``q + dt qdot`` within the joint range (from inside),
    never exceeds the speed limits, and points back inside from outside."""
    kin = _kin(model)
    vmax = np.full(kin.n, 1.5)
    lim = JointBoxLimit(kin, vmax, gain=0.5)
    assert isinstance(lim, Limit)
    d = mujoco.MjData(kin.model)
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(kin.range[:, 0]), kin.range[:, 0], -3.0)
    hi = np.where(np.isfinite(kin.range[:, 1]), kin.range[:, 1], 3.0)
    dt = 0.01
    for _ in range(50):
        q = rng.uniform(lo - 0.2, hi + 0.2)
        kin.set_q(d, q)
        c = lim.compute_constraint(d, dt)
        assert c.lb is not None and c.ub is not None
        assert np.all(c.lb <= c.ub) and np.all(np.abs(c.lb) <= vmax) and np.all(np.abs(c.ub) <= vmax)
        for qdot in (c.lb, c.ub):
            nxt = q + dt * qdot
            inside = (q >= lo) & (q <= hi)
            assert np.all(nxt[inside] >= lo[inside] - 1e-12) and np.all(nxt[inside] <= hi[inside] + 1e-12)
        assert np.all(c.lb[q < lo] > 0) and np.all(c.ub[q > hi] < 0)


def test_joint_box_follows_the_working_set() -> None:
    kin = _kin("kuka_iiwa14.xml")
    lim = JointBoxLimit(kin, np.arange(1.0, 8.0), gain=0.5)
    keep = np.array([0, 2, 3, 6])
    lim.set_working(WorkingJoints(keep, kin.qpos_ids[keep], kin.dof_ids[keep]))
    d = mujoco.MjData(kin.model)
    mujoco.mj_forward(kin.model, d)
    c = lim.compute_constraint(d, 0.01)
    assert c.ub is not None and c.ub.shape == (4,)
    assert np.all(c.ub <= np.arange(1.0, 8.0)[keep])


def test_joint_box_rejects_bad_limits() -> None:
    kin = _kin("planar3r.xml", "planar-xy")
    with pytest.raises(InputError, match="velocity limits"):
        JointBoxLimit(kin, np.array([1.0, -1.0, 1.0]), 0.5)
    with pytest.raises(InputError, match="limit_gain"):
        JointBoxLimit(kin, np.ones(3), 1.5)


def _moved_geoms_brute_force(kin: ArmKinematics) -> list[int]:
    """Geoms on bodies that some arm joint moves (walking each body's ancestors), without the
    first moving body's own geoms."""
    m = kin.model
    joint_bodies = {int(m.jnt_bodyid[j]) for j in kin.joint_ids}
    moved = set()
    for b in range(m.nbody):
        a = b
        while a > 0:
            if a in joint_bodies:
                moved.add(b)
                break
            a = int(m.body_parentid[a])
    first = int(m.jnt_bodyid[kin.joint_ids[0]])
    return [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in moved and int(m.geom_bodyid[g]) != first]


@pytest.mark.parametrize("model", ["kuka_iiwa14.xml", "franka_panda.xml", "planar3r.xml", "planar4r.xml"])
def test_floor_limit_sees_the_arm_geoms(model: str) -> None:
    kin = _kin(model)
    assert arm_geoms(kin) == _moved_geoms_brute_force(kin)
    floor = FloorLimit.for_model(kin, 0.01)
    has_floor = mujoco.mj_name2id(kin.model, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0
    assert (floor is not None) == (has_floor and bool(arm_geoms(kin)))


def test_floor_rows_stop_a_descent_into_the_floor() -> None:
    """With the iiwa's wrist just above the floor, the floor rows forbid the joint velocity
    that drives the closest geom straight down, and allow its opposite."""
    kin = _kin("kuka_iiwa14.xml")
    floor = FloorLimit.for_model(kin, 0.01)
    assert floor is not None
    d = mujoco.MjData(kin.model)
    q = np.array([0.0, 1.9, 0.0, -0.3, 0.0, 0.0, 0.0])  # leaning far forward and down
    kin.set_q(d, q)
    mujoco.mj_forward(kin.model, d)
    if not floor.near(d):
        pytest.skip("configuration not near the floor on this model")
    c = floor.compute_constraint(d, 0.01)
    assert c.G is not None and c.h is not None and c.G.shape[1] == kin.n
    down = np.zeros(kin.n)
    down[1] = 1.0  # leaning further
    up = -down
    assert np.any(c.G @ (50 * down) > c.h)
    assert np.all(c.G @ (0.1 * up) <= c.h + 1e-9)
