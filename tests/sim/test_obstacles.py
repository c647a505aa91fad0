"""Obstacles: ``[[obstacles]]`` parsed strictly (one-line errors naming file and field), added
to the MuJoCo model as static geoms, the clearance query against closed-form distances, the
obstacle limit's rows against finite differences of MuJoCo's distance, and a run that keeps
clear where the same motion without the limit goes through the obstacle."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import PLANAR3R

from ftcontrol.control.limits import ObstacleLimit, make_limit
from ftcontrol.control.limits.obstacles import OBSTACLE_PREFIX, obstacle_geoms
from ftcontrol.errors import ScenarioError
from ftcontrol.experiments import run_scenario
from ftcontrol.sim.clearance import Clearance
from ftcontrol.sim.physics import load_arm
from ftcontrol.sim.scenario import load_scenario

BASE = f"""
name = "obstacle-line"
[model]
path = "{PLANAR3R.as_posix()}"
task = "planar-xy"
[path]
type = "line"
duration = 3.0
offset = [-0.3, 0.3, 0.0]
settle = 0.2
[controller]
strategy = "min-norm"
[initial]
q = [0.0, 1.5, -1.0]
"""

SPHERE = '\n[[obstacles]]\ntype = "sphere"\nposition = [0.82, 0.5, 0.0]\nradius = 0.14\n'


def _scenario(tmp_path: Path, extra: str, name: str = "s") -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(BASE + extra)
    return p


@pytest.mark.parametrize(
    ("table", "field", "words"),
    [
        ('type = "sphere"\nposition = [0, 1, 0]\nradius = -0.1', "[[obstacles]] #1.radius", "0.1"),
        ('type = "cone"\nposition = [0, 1, 0]', "[[obstacles]] #1", "sphere"),
        ('type = "box"\nposition = [0, 1, 0]\nradius = 0.1\nsize = [0.1, 0.1, 0.1]', "[[obstacles]] #1.radius", ""),
        ('type = "box"\nposition = [0, 1]\nsize = [0.1, 0.1, 0.1]', "[[obstacles]] #1.position", "3"),
        ('type = "capsule"\nposition = [0, 1, 0]\nradius = 0.1\nhalf_length = 0.2\nquat = [1, 0, 0, 0]\nrpy = [0, 0, 1]',
         "[[obstacles]] #1", "not both"),
        ('type = "sphere"\nposition = [0, 1, 0]\nradius = "0.1"', "[[obstacles]] #1.radius", ""),
    ],
)
def test_bad_obstacle_is_one_line_naming_file_and_field(tmp_path: Path, table: str, field: str, words: str) -> None:
    p = _scenario(tmp_path, f"\n[[obstacles]]\n{table}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert "\n" not in msg and str(p) in msg and field in msg and words in msg, msg


def test_obstacles_become_static_geoms_of_the_right_shape(tmp_path: Path) -> None:
    extra = (SPHERE + '\n[[obstacles]]\ntype = "box"\nposition = [2.0, 1.0, 0.0]\nsize = [0.1, 0.2, 0.3]\nrpy = [0, 0, 0.5]\n'
             '\n[[obstacles]]\ntype = "capsule"\nposition = [-1.0, 1.0, 0.0]\nradius = 0.05\nhalf_length = 0.3\n')
    model, _, _ = load_arm(load_scenario(_scenario(tmp_path, extra)))
    ids = obstacle_geoms(model)
    assert [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in ids] == [f"{OBSTACLE_PREFIX}{k}" for k in (1, 2, 3)]
    assert [int(model.geom_type[g]) for g in ids] == [int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_BOX),
                                                     int(mujoco.mjtGeom.mjGEOM_CAPSULE)]
    assert all(int(model.geom_bodyid[g]) == 0 for g in ids)  # the world body: static
    np.testing.assert_allclose(model.geom_size[ids[1]], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(model.geom_quat[ids[1]], [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-12)
    np.testing.assert_allclose(model.geom_pos[ids[2]], [-1.0, 1.0, 0.0])


def test_clearance_matches_closed_form_distances(tmp_path: Path) -> None:
    """At q = 0 the links lie on the x axis as capsules of radius 0.04 from (0,0) to (3,0): a
    sphere above the axis at height y is y - 0.04 - r away; a box whose face is at y0 is
    y0 - 0.04 away; a capsule crossing the arm overlaps it."""
    sphere = '\n[[obstacles]]\ntype = "sphere"\nposition = [1.5, 0.5, 0.0]\nradius = 0.1\n'
    box = '\n[[obstacles]]\ntype = "box"\nposition = [2.5, -0.5, 0.0]\nsize = [0.1, 0.2, 0.1]\n'
    capsule = '\n[[obstacles]]\ntype = "capsule"\nposition = [0.5, 0.0, 0.0]\nradius = 0.05\nhalf_length = 0.3\nrpy = [1.5707963, 0, 0]\n'
    q0 = np.zeros(3)
    assert Clearance.for_scenario(load_scenario(_scenario(tmp_path, sphere, "a")))(q0) == pytest.approx(0.5 - 0.04 - 0.1, abs=1e-9)
    assert Clearance.for_scenario(load_scenario(_scenario(tmp_path, box, "b")))(q0) == pytest.approx(0.3 - 0.04, abs=1e-9)
    assert Clearance.for_scenario(load_scenario(_scenario(tmp_path, capsule, "c")))(q0) < -0.05
    free = Clearance.for_scenario(load_scenario(_scenario(tmp_path, "", "d")))
    assert not free.has_obstacles and free(q0) == free.cap


@pytest.mark.parametrize(
    "obstacle",
    [
        '\n[[obstacles]]\ntype = "sphere"\nposition = [1.2, 0.9, 0.0]\nradius = 0.1\n',
        '\n[[obstacles]]\ntype = "box"\nposition = [1.25, 0.9, 0.0]\nsize = [0.05, 0.1, 0.2]\nrpy = [0, 0, 0.4]\n',
        '\n[[obstacles]]\ntype = "capsule"\nposition = [1.25, 0.9, 0.0]\nradius = 0.05\nhalf_length = 0.2\nrpy = [0.3, 1.2, 0]\n',
        '\n[[obstacles]]\ntype = "sphere"\nposition = [1.12, 0.9, 0.0]\nradius = 0.1\n',  # overlapping the link
    ],
)
def test_rows_are_minus_the_gradient_of_the_distance(tmp_path: Path, obstacle: str) -> None:
    """G = -grad_q d (so G qdot = -d_dot) and h = xi (d - d_s)/(d_i - d_s), d by MuJoCo: the
    nearest pair's row against central differences of the clearance (the smallest distance)."""
    sc = load_scenario(_scenario(tmp_path, obstacle))
    _, kin, _ = load_arm(sc)
    limit = make_limit({"type": "obstacles", "margin": 0.02, "influence": 0.3, "approach_speed": 0.7}, _context(kin))
    assert isinstance(limit, ObstacleLimit)
    query = Clearance(kin, cap=5.0)
    q = np.array([0.1, 1.4, -0.9])
    data = mujoco.MjData(kin.model)
    data.qpos[kin.qpos_ids] = q
    mujoco.mj_forward(kin.model, data)
    G, h, d = limit.rows(data)
    assert G.shape[0] >= 1 and np.all(d < 0.02 + 0.3)
    k = int(np.argmin(d))
    eps = 1e-6
    grad = np.array([(query(q + eps * e) - query(q - eps * e)) / (2 * eps) for e in np.eye(3)])
    np.testing.assert_allclose(G[k, kin.dof_ids], -grad, atol=2e-5)
    assert d[k] == pytest.approx(query(q), abs=1e-12)
    np.testing.assert_allclose(h, 0.7 * (d - 0.02) / 0.3, atol=1e-12)


def _context(kin: object) -> object:
    from ftcontrol.control.limits import LimitContext

    return LimitContext(kin, np.full(3, 2.0))  # type: ignore[arg-type]


def test_a_run_keeps_the_margin_where_the_free_motion_goes_through(tmp_path: Path) -> None:
    """The min-norm motion of this line passes 4 cm inside the sphere; with the sphere in the
    scenario the limit (default margin 2 cm) keeps every control step's measured
    configuration at least 2 cm away (MuJoCo's mj_geomDistance on the physics' q), and the
    task is still done (the redundancy carries the avoidance)."""
    sc = load_scenario(_scenario(tmp_path, SPHERE))
    query = Clearance.for_scenario(sc)
    free = run_scenario(sc.with_overrides(obstacles=[]), log=False)
    assert query.many(free.record.q).min() < -0.02
    kept = run_scenario(sc, log=False)
    assert query.many(kept.record.q).min() >= 0.02 - 1e-6
    assert kept.summary["task_completed"] is True


def test_a_start_inside_an_obstacle_is_refused(tmp_path: Path) -> None:
    p = _scenario(tmp_path, '\n[[obstacles]]\ntype = "sphere"\nposition = [1.0, 0.0, 0.0]\nradius = 0.2\n')
    with pytest.raises(ScenarioError, match=r"\[\[obstacles\]\].*overlaps an obstacle"):
        run_scenario(load_scenario(p), log=False)


def test_the_iiwa_keeps_the_margin_around_a_ball_in_its_way() -> None:
    """The iiwa position task (four degrees of redundancy): a 5 cm ball 10 cm beyond the
    farthest point link 6 reaches in the free run (which then passes 3 cm inside it) is
    kept 2 cm away at every control step, and the task is done."""
    from conftest import SCENARIOS

    sc = load_scenario(SCENARIOS / "campaign_iiwa.toml").with_overrides(failures=[])
    free = run_scenario(sc, log=False)
    sim, q = free.simulation, free.record.q
    d = mujoco.MjData(sim.model)
    pts = []
    for k in range(0, len(q), 20):
        d.qpos[sim.kinematics.qpos_ids] = q[k]
        mujoco.mj_kinematics(sim.model, d)
        pts.append(d.xpos[sim.model.body("link6").id].copy())
    P = np.array(pts)
    far = int(np.argmax(np.linalg.norm(P - P[0], axis=1)))
    centre = P[far] + 0.10 * (P[far] - P[0]) / np.linalg.norm(P[far] - P[0])
    kept_sc = sc.with_overrides(obstacles=[{"type": "sphere", "position": centre.tolist(), "radius": 0.05}])
    query = Clearance.for_scenario(kept_sc)
    assert query.many(q).min() < 0.0
    kept = run_scenario(kept_sc, log=False)
    assert query.many(kept.record.q).min() >= 0.02 - 1e-6
    assert kept.summary["task_completed"] is True
