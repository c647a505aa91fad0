"""Tests of ftcontrol.sim.trajectories: end-effector target paths."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ftcontrol.errors import ScenarioError
from ftcontrol.sim.path_specs import ALLOWED_KEYS, PATH_TYPES, make_path
from ftcontrol.sim.trajectories import (
    CirclePath,
    FigureEightPath,
    Path,
    quat_exp,
    quat_log,
    rpy_to_quat,
)

P0 = np.array([0.4, -0.1, 0.6])
Q0 = np.array([0.5, 0.5, -0.5, 0.5])  # unit, w > 0

SPECS: dict[str, dict[str, Any]] = {
    "hold": {"type": "hold", "duration": 2.0},
    "line": {"type": "line", "duration": 2.0, "offset": [0.1, -0.2, 0.05]},
    "line-end": {"type": "line", "duration": 1.5, "end": [0.2, 0.3, 0.4]},
    "circle": {"type": "circle", "duration": 4.0, "radius": 0.1, "normal": [0, 0, 1]},
    "circle-center": {
        "type": "circle",
        "duration": 4.0,
        "radius": 0.15,
        "normal": [0.2, 1.0, 0.3],
        "center": [0.45, 0.0, 0.55],
        "turns": 2,
    },
    "figure-eight": {"type": "figure-eight", "duration": 5.0, "size": 0.1, "normal": [1, 0, 0]},
    "figure-eight-center": {
        "type": "figure-eight",
        "duration": 5.0,
        "size": 0.12,
        "normal": [0, 1, 1],
        "center": [0.3, 0.0, 0.5],
        "turns": 1.5,
    },
    "waypoints": {
        "type": "waypoints",
        "points": [
            {"time": 1.0, "position": [0.5, 0.0, 0.6], "quat": [0.0, 1.0, 0.0, 0.0]},
            {"time": 2.5, "position": [0.5, 0.2, 0.5]},
            {"time": 3.0, "position": [0.3, 0.2, 0.5], "rpy": [0.3, -0.2, 1.0]},
            {"time": 4.0, "position": [0.3, 0.2, 0.5], "quat": [-0.2, 0.9, 0.1, -0.3]},
        ],
        "duration": 4.5,
    },
}


def build(name: str) -> Path:
    return make_path(SPECS[name], start_position=P0, start_quat=Q0)


def same_rotation(qa: np.ndarray, qb: np.ndarray, tol: float = 1e-9) -> bool:
    qa = qa / np.linalg.norm(qa)
    qb = qb / np.linalg.norm(qb)
    return abs(abs(float(qa @ qb)) - 1.0) < tol


def fd_angular_velocity(path: Path, t: float, h: float) -> np.ndarray:
    """World-frame angular velocity from a central difference of quaternions (via MuJoCo)."""
    qp, qm = path.sample(t + h).quat, path.sample(t - h).quat
    qm_inv = np.zeros(4)
    mujoco.mju_negQuat(qm_inv, qm)
    dq = np.zeros(4)
    mujoco.mju_mulQuat(dq, qp, qm_inv)  # world frame: qp = dq * qm
    if dq[0] < 0:
        dq = -dq
    omega = np.zeros(3)
    mujoco.mju_quat2Vel(omega, dq, 2.0 * h)
    return omega


@pytest.mark.parametrize("name", list(SPECS))
def test_starts_at_start_pose_at_rest(name: str) -> None:
    path = build(name)
    s0 = path.sample(0.0)
    np.testing.assert_allclose(s0.position, P0, atol=1e-12)
    np.testing.assert_allclose(s0.quat, Q0, atol=1e-12)
    for t in (0.0, path.duration):
        sample = path.sample(t)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(sample.angular_velocity, 0.0, atol=1e-12)
    # before 0: the start
    early = path.sample(-1.0)
    np.testing.assert_allclose(early.position, P0, atol=1e-12)
    np.testing.assert_allclose(early.velocity, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", list(SPECS))
def test_after_duration_is_end_at_rest(name: str) -> None:
    path = build(name)
    end = path.sample(path.duration)
    for t in (path.duration + 1e-6, path.duration + 10.0):
        late = path.sample(t)
        np.testing.assert_allclose(late.position, end.position, atol=1e-12)
        np.testing.assert_allclose(late.quat, end.quat, atol=1e-12)
        np.testing.assert_array_equal(late.velocity, 0.0)
        np.testing.assert_array_equal(late.angular_velocity, 0.0)


@pytest.mark.parametrize("name", list(SPECS))
def test_analytic_velocities_match_finite_differences(name: str) -> None:
    path = build(name)
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    h = 1e-6
    times = rng.uniform(2 * h, path.duration - 2 * h, size=25)
    for t in times:
        sample = path.sample(t)
        fd_v = (path.sample(t + h).position - path.sample(t - h).position) / (2 * h)
        np.testing.assert_allclose(sample.velocity, fd_v, atol=1e-6, err_msg=f"t={t}")
        np.testing.assert_allclose(sample.angular_velocity, fd_angular_velocity(path, t, h), atol=1e-6)
        assert abs(np.linalg.norm(sample.quat) - 1.0) < 1e-12


@pytest.mark.parametrize("name", list(SPECS))
def test_positions_for_plotting(name: str) -> None:
    path = build(name)
    pts = path.positions(50)
    assert pts.shape == (50, 3)
    np.testing.assert_allclose(pts[0], P0, atol=1e-12)
    np.testing.assert_allclose(pts[-1], path.sample(path.duration).position, atol=1e-12)
    assert path.positions().shape == (200, 3)


@pytest.mark.parametrize("name", list(SPECS))
def test_positions_array_code_equals_sample(name: str) -> None:
    """The array code of ``positions`` gives ``sample(t).position`` at every time (to rounding)."""
    path = build(name)
    times = np.linspace(0.0, path.duration, 401)
    expected = np.array([path.sample(float(t)).position for t in times])
    np.testing.assert_allclose(path.positions(401), expected, rtol=0, atol=1e-13)


def test_non_waypoint_paths_hold_orientation() -> None:
    for name in SPECS:
        if name == "waypoints":
            continue
        path = build(name)
        for t in np.linspace(0, path.duration, 7):
            np.testing.assert_allclose(path.sample(t).quat, Q0, atol=1e-15)


def test_hold_is_constant() -> None:
    path = build("hold")
    for t in np.linspace(0, 2, 5):
        np.testing.assert_allclose(path.sample(t).position, P0)


def test_line_reaches_end_and_offset() -> None:
    off = build("line")
    np.testing.assert_allclose(off.sample(off.duration).position, P0 + np.array([0.1, -0.2, 0.05]), atol=1e-12)
    mid = off.sample(off.duration / 2).position
    np.testing.assert_allclose(mid, P0 + 0.5 * np.array([0.1, -0.2, 0.05]), atol=1e-12)
    end = build("line-end")
    np.testing.assert_allclose(end.sample(end.duration).position, [0.2, 0.3, 0.4], atol=1e-12)


def test_circle_without_center_passes_through_start_and_closes() -> None:
    path = build("circle")
    assert isinstance(path, CirclePath)
    np.testing.assert_allclose(path.normal, [0, 0, 1])
    # fixed in-plane axis: projection of world x
    np.testing.assert_allclose(path.u, [1, 0, 0])
    np.testing.assert_allclose(path.center, P0 - 0.1 * np.array([1, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(path.sample(path.duration).position, P0, atol=1e-12)
    for t in np.linspace(0, path.duration, 37):
        p = path.sample(t).position
        assert abs(np.linalg.norm(p - path.center) - 0.1) < 1e-12
        assert abs(float((p - path.center) @ path.normal)) < 1e-12
    # halfway through a single turn: diametrically opposite the start
    np.testing.assert_allclose(path.sample(path.duration / 2).position, P0 - 0.2 * path.u, atol=1e-12)


def test_circle_normal_along_x_falls_back_to_y() -> None:
    path = make_path(
        {"type": "circle", "duration": 1.0, "radius": 0.2, "normal": [-3.0, 0, 0]}, start_position=P0, start_quat=Q0
    )
    assert isinstance(path, CirclePath)
    np.testing.assert_allclose(path.normal, [-1, 0, 0])
    np.testing.assert_allclose(path.u, [0, 1, 0])
    np.testing.assert_allclose(np.cross(path.u, path.v), path.normal, atol=1e-15)


def test_circle_with_center_blends_onto_circle() -> None:
    path = build("circle-center")
    assert isinstance(path, CirclePath)
    c, n, r = np.array([0.45, 0.0, 0.55]), path.normal, 0.15
    np.testing.assert_allclose(np.linalg.norm(n), 1.0)
    np.testing.assert_allclose(path.center, c)
    # u points from the center toward the start's in-plane projection
    d = P0 - c
    proj = d - (d @ n) * n
    np.testing.assert_allclose(path.u, proj / np.linalg.norm(proj), atol=1e-12)
    # after the blend (first 20 %) every point is on the circle, in the plane
    for t in np.linspace(0.2 * path.duration, path.duration, 41):
        p = path.sample(t).position
        assert abs(np.linalg.norm(p - c) - r) < 1e-12
        assert abs(float((p - c) @ n)) < 1e-12
    # two full turns: ends on the circle point nearest the start
    np.testing.assert_allclose(path.sample(path.duration).position, c + r * path.u, atol=1e-12)


def test_circle_with_center_through_start_needs_no_blend() -> None:
    c = P0 - np.array([0.0, 0.1, 0.0])
    spec = {"type": "circle", "duration": 2.0, "radius": 0.1, "normal": [0, 0, 1], "center": list(c)}
    path = make_path(spec, start_position=P0, start_quat=Q0)
    assert isinstance(path, CirclePath)
    np.testing.assert_allclose(path.blend_offset, 0.0, atol=1e-15)
    np.testing.assert_allclose(path.u, [0, 1, 0], atol=1e-15)
    for t in np.linspace(0, 2.0, 21):
        assert abs(np.linalg.norm(path.sample(t).position - c) - 0.1) < 1e-12


def test_figure_eight_crosses_center() -> None:
    path = build("figure-eight")
    assert isinstance(path, FigureEightPath)
    np.testing.assert_allclose(path.center, P0)
    # s = 1/2 at t = T/2, so theta = pi: back at the crossing point
    np.testing.assert_allclose(path.sample(path.duration / 2).position, P0, atol=1e-12)
    np.testing.assert_allclose(path.sample(path.duration).position, P0, atol=1e-12)
    pts = path.positions(400) - P0
    np.testing.assert_allclose(pts @ path.normal, 0.0, atol=1e-12)
    assert np.max(np.abs(pts @ path.u)) == pytest.approx(0.1, rel=1e-3)
    assert np.max(np.abs(pts @ path.v)) == pytest.approx(0.05, rel=1e-3)


def test_figure_eight_with_center() -> None:
    path = build("figure-eight-center")
    assert isinstance(path, FigureEightPath)
    c = np.array([0.3, 0.0, 0.5])
    # s = 1/3 -> theta = 2 pi * 1.5 / 3 = pi: the crossing point (after the blend)
    t_third = _time_of_s(1.0 / 3.0) * path.duration
    np.testing.assert_allclose(path.sample(t_third).position, c, atol=1e-9)
    # 1.5 turns ends at theta = 3 pi, the crossing point again
    np.testing.assert_allclose(path.sample(path.duration).position, c, atol=1e-12)
    for t in np.linspace(0.2 * path.duration, path.duration, 11):
        assert abs(float((path.sample(t).position - c) @ path.normal)) < 1e-12


def _time_of_s(target: float) -> float:
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if 10 * mid**3 - 15 * mid**4 + 6 * mid**5 < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_waypoints_hit_each_waypoint() -> None:
    path = build("waypoints")
    assert path.duration == 4.5
    points = SPECS["waypoints"]["points"]
    quat = Q0
    for wp in points:
        sample = path.sample(wp["time"])
        np.testing.assert_allclose(sample.position, wp["position"], atol=1e-12)
        if "quat" in wp:
            quat = np.array(wp["quat"], dtype=float)
        elif "rpy" in wp:
            quat = rpy_to_quat(wp["rpy"])
        assert same_rotation(sample.quat, quat), (wp, sample.quat)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(sample.angular_velocity, 0.0, atol=1e-12)
    # the waypoint without orientation keeps the previous one along its whole segment
    for t in np.linspace(1.0, 2.5, 7):
        assert same_rotation(path.sample(t).quat, np.array([0.0, 1.0, 0.0, 0.0]))
    # held after the last waypoint
    np.testing.assert_allclose(path.sample(4.2).position, points[-1]["position"])


def test_waypoints_default_duration_and_shortest_arc() -> None:
    q_far = -Q0  # same rotation, opposite sign: no motion expected
    spec = {"type": "waypoints", "points": [{"time": 2.0, "position": list(P0), "quat": list(q_far)}]}
    path = make_path(spec, start_position=P0, start_quat=Q0)
    assert path.duration == 2.0
    for t in np.linspace(0, 2, 9):
        np.testing.assert_allclose(path.sample(t).angular_velocity, 0.0, atol=1e-12)
        assert same_rotation(path.sample(t).quat, Q0)
    # a 90 degree turn about z: peak angular speed is (pi/2) * max(ds/dt) = (pi/2) * 1.875 / T
    spec = {
        "type": "waypoints",
        "points": [{"time": 1.0, "position": list(P0), "rpy": [0.0, 0.0, math.pi / 2]}],
    }
    path = make_path(spec, start_position=P0, start_quat=np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(path.sample(0.5).angular_velocity, [0, 0, math.pi / 2 * 1.875], atol=1e-12)


def test_rpy_is_extrinsic_xyz() -> None:
    rpy = np.array([0.3, -0.7, 1.1])
    expected = np.zeros(4)
    mujoco.mju_euler2Quat(expected, rpy, "XYZ")  # uppercase: extrinsic (fixed) axes
    assert same_rotation(rpy_to_quat(rpy), expected, tol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_quat_exp_log_roundtrip(r: list[float]) -> None:
    rv = np.array(r)
    q = quat_exp(rv)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(quat_log(q), rv, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    radius=st.floats(0.01, 1.0),
    normal=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(lambda n: np.linalg.norm(n) > 0.1),
    turns=st.floats(0.25, 3.0),
    t=st.floats(0.0, 1.0),
)
def test_circle_property(radius: float, normal: list[float], turns: float, t: float) -> None:
    spec = {"type": "circle", "duration": 1.0, "radius": radius, "normal": normal, "turns": turns}
    path = make_path(spec, start_position=P0, start_quat=Q0)
    assert isinstance(path, CirclePath)
    p = path.sample(t).position
    assert abs(np.linalg.norm(p - path.center) - radius) < 1e-9
    assert abs(float((p - path.center) @ path.normal)) < 1e-9
    np.testing.assert_allclose(path.sample(0.0).position, P0, atol=1e-12)


def test_public_tables() -> None:
    assert set(PATH_TYPES) == set(ALLOWED_KEYS)
    assert all("type" in keys and "duration" in keys for keys in ALLOWED_KEYS.values())


_BAD_SPECS: list[tuple[dict[str, Any], str]] = [
    ({"type": "line", "offset": [0, 0, 0.1]}, "[path].duration"),
    ({"type": "hold", "duration": -1.0}, "[path].duration"),
    ({"type": "hold", "duration": 0}, "[path].duration"),
    ({"type": "hold", "duration": float("nan")}, "[path].duration"),
    ({"type": "hold", "duration": float("inf")}, "[path].duration"),
    ({"type": "hold", "duration": "2"}, "[path].duration"),
    ({"type": "hold", "duration": True}, "[path].duration"),
    ({"type": "line", "duration": 1.0, "offset": [0, float("nan"), 0]}, "[path].offset"),
    ({"type": "line", "duration": 1.0, "offset": [0, 0]}, "[path].offset"),
    ({"type": "line", "duration": 1.0, "end": [0, 0, 0], "offset": [0, 0, 0]}, "[path].offset"),
    ({"type": "line", "duration": 1.0}, "[path].end"),
    ({"type": "circle", "duration": 1.0, "radius": 0.0, "normal": [0, 0, 1]}, "[path].radius"),
    ({"type": "circle", "duration": 1.0, "radius": -0.1, "normal": [0, 0, 1]}, "[path].radius"),
    ({"type": "circle", "duration": 1.0, "normal": [0, 0, 1]}, "[path].radius"),
    ({"type": "circle", "duration": 1.0, "radius": 0.1, "normal": [0, 0, 0]}, "[path].normal"),
    ({"type": "circle", "duration": 1.0, "radius": 0.1}, "[path].normal"),
    ({"type": "circle", "duration": 1.0, "radius": 0.1, "normal": [0, 0, 1], "turns": 0}, "[path].turns"),
    ({"type": "circle", "duration": 1.0, "radius": 0.1, "normal": [0, 0, 1], "center": [0, 0]}, "[path].center"),
    ({"type": "circle", "duration": 1.0, "radius": 0.1, "normal": [0, 0, 1], "size": 0.1}, "[path].size"),
    ({"type": "figure-eight", "duration": 1.0, "size": -1, "normal": [0, 0, 1]}, "[path].size"),
    ({"type": "figure-eight", "duration": 1.0, "size": 0.1, "normal": [0, 0, 0]}, "[path].normal"),
    ({"type": "hold", "duration": 1.0, "radius": 0.1}, "[path].radius"),
    ({"type": "spiral", "duration": 1.0}, "[path].type"),
    ({"duration": 1.0}, "[path].type"),
    ({"type": "waypoints"}, "[path].points"),
    ({"type": "waypoints", "points": []}, "[path].points"),
    ({"type": "waypoints", "points": [{"time": 0.0, "position": [0, 0, 0]}]}, "[path].points[0].time"),
    (
        {"type": "waypoints", "points": [{"time": 1.0, "position": [0, 0, 0]}, {"time": 1.0, "position": [0, 0, 0]}]},
        "[path].points[1].time",
    ),
    (
        {"type": "waypoints", "points": [{"time": 2.0, "position": [0, 0, 0]}, {"time": 1.0, "position": [0, 0, 0]}]},
        "[path].points[1].time",
    ),
    ({"type": "waypoints", "points": [{"position": [0, 0, 0]}]}, "[path].points[0].time"),
    ({"type": "waypoints", "points": [{"time": 1.0}]}, "[path].points[0].position"),
    ({"type": "waypoints", "points": [{"time": 1.0, "position": [0, 0, 0], "speed": 1}]}, "[path].points[0].speed"),
    (
        {"type": "waypoints", "points": [{"time": 1.0, "position": [0, 0, 0], "quat": [0, 0, 0, 0]}]},
        "[path].points[0].quat",
    ),
    (
        {"type": "waypoints", "points": [{"time": 1.0, "position": [0, 0, 0], "quat": [1, 0, 0, 0], "rpy": [0, 0, 0]}]},
        "[path].points[0].rpy",
    ),
    ({"type": "waypoints", "duration": 0.5, "points": [{"time": 1.0, "position": [0, 0, 0]}]}, "[path].duration"),
]


@pytest.mark.parametrize(("spec", "field"), _BAD_SPECS)
def test_invalid_specs_raise_scenario_error(spec: dict[str, Any], field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        make_path(spec, start_position=P0, start_quat=Q0, source="scenario.toml")
    assert field in str(info.value)
    assert info.value.field is not None and info.value.field.startswith(field)
    assert str(info.value).startswith("scenario.toml: ")


def test_unknown_key_lists_allowed_keys() -> None:
    with pytest.raises(ScenarioError, match=r"\[path\]\.speed") as info:
        make_path({"type": "line", "duration": 1.0, "end": [0, 0, 0], "speed": 2}, start_position=P0, start_quat=Q0)
    for key in ALLOWED_KEYS["line"]:
        assert key in str(info.value)
