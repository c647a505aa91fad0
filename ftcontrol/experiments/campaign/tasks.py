"""Diverse tasks for campaigns: ``--tasks N`` draws N variants of a scenario's task.

One path per arm is one sample. A variant keeps the scenario's arm, path type, duration and
tolerances and draws, from a seeded generator,

* a start configuration uniformly within the joint limits (0.15 rad inside them), whose
  end-effector pose is the path's start, then a second configuration on that pose's
  self-motion manifold (a uniform draw projected onto the pose by damped least squares,
  :func:`~ftcontrol.sim.start_search.project_to_pose`) as the start of the run: the start
  pose and the start configuration are drawn independently;
* the path's size, the scenario's (``radius``, ``size``, the length of a line's
  ``offset``) times a factor uniform in ``[0.5, 1.5]``;
* its orientation: a uniformly random unit ``normal`` for circles and figure eights, a
  uniformly random direction for a line's ``offset`` (both kept in the x-y plane for planar
  tasks, whose task has no z row).

A variant is used only if it is reachable: every one of ``checks`` points along the path is
reached by inverse kinematics from the previous one (within the joint limits, to 1e-9 of the
task error), no point is beyond the arm's reach, and for a model with a floor every point is
5 cm above it. Draws that fail are discarded and drawn again (at most ``50 N`` draws). The
variants depend only on the scenario and the seed, not on the number of workers.

A scenario with ``[[obstacles]]`` (the research line's setting: random start and goal among
random obstacles, Jamisola, Maciejewski and Roberts) gets them redrawn in every variant:
each keeps its type, size and orientation and gets a centre uniform over the arm's
workspace (the disk of radius ``0.95 reach`` around the base in the plane of the
scenario's obstacle for planar tasks, else the ball; not within ``0.25 reach`` of the base).
A draw is kept when the start configuration keeps ``margin + 2 cm`` from every obstacle and
every path point ``margin + 5 cm`` (``margin``: the obstacle limit's); else the obstacles
are drawn again (at most 200 times, then the whole variant is drawn again). Nothing makes
the obstacles avoid the arm's motion: avoiding them is the controller's (or the planner's).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import InputError
from ftcontrol.sim.path_specs import make_path
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.physics import scenario_kinematics
from ftcontrol.sim.start_search import project_to_pose

__all__ = ["TaskVariant", "apply_variant", "draw_obstacles", "draw_task_variants"]

FloatArray = NDArray[np.float64]

SUPPORTED = ("hold", "line", "circle", "figure-eight")
_MARGIN = 0.15  # rad inside the joint limits for the drawn configurations
_FLOOR_CLEARANCE = 0.05  # m


class TaskVariant(NamedTuple):
    """One drawn task.

    Attributes:
        index: 0-based index of the variant.
        q: the start configuration (rad), one per arm joint.
        path: the ``[path]`` table of the variant (no ``center``: the path starts at the
            start configuration's end effector).
        params: flat description for result rows: start position (m), size (m), normal or
            direction components.
    """

    # ``index`` is a public field of an exported type, so it keeps its name although it
    # shadows ``tuple.index``; the method is not used on this tuple.
    index: int  # type: ignore[assignment]
    q: tuple[float, ...]
    path: dict[str, Any]
    params: dict[str, float]
    obstacles: tuple[dict[str, Any], ...] = ()


def apply_variant(sc: Scenario, v: TaskVariant) -> Scenario:
    """The scenario with the variant's path and start configuration (``initial.mode = "q"``,
    no start noise; other initial settings kept)."""
    initial = sc.initial.model_dump()
    initial.update(mode="q", q=list(v.q), noise=0.0, key=None, optimize_from=None)
    if sc.initial.resolved_mode == "optimize":
        initial.update(mode="optimize", optimize_from="q")
    if v.obstacles:
        return sc.with_overrides(path=v.path, initial=initial, obstacles=list(v.obstacles))
    return sc.with_overrides(path=v.path, initial=initial)


def _unit(rng: np.random.Generator, planar: bool) -> FloatArray:
    while True:
        x = rng.normal(size=3)
        if planar:
            x[2] = 0.0
        n = float(np.linalg.norm(x))
        if n > 1e-6:
            return x / n


def _draw_path(base: dict[str, Any], rng: np.random.Generator, planar: bool) -> tuple[dict[str, Any], dict[str, float]]:
    path = {k: v for k, v in base.items() if k != "center"}
    factor = float(rng.uniform(0.5, 1.5))
    params: dict[str, float] = {"size_factor": factor}
    kind = path["type"]
    if kind in ("circle", "figure-eight"):
        key = "radius" if kind == "circle" else "size"
        path[key] = float(path[key]) * factor
        normal = np.array([0.0, 0.0, 1.0]) if planar else _unit(rng, False)
        path["normal"] = normal.tolist()
        params.update({key: path[key], "nx": normal[0], "ny": normal[1], "nz": normal[2]})
    elif kind == "line":
        p0 = np.zeros(3) if path.get("offset") is None else np.asarray(path["offset"], dtype=float)
        length = float(np.linalg.norm(p0)) or 0.1
        direction = _unit(rng, planar)
        path["offset"] = (direction * length * factor).tolist()
        path.pop("end", None)
        params.update({"length": length * factor, "dx": direction[0], "dy": direction[1], "dz": direction[2]})
    return path, params


def _reachable(kin: ArmKinematics, q: FloatArray, path: dict[str, Any], checks: int) -> bool:
    pos0, R0 = kin.forward(q)
    pos0 = pos0.copy()
    quat0 = np.empty(4)
    mujoco.mju_mat2Quat(quat0, np.asarray(R0, dtype=np.float64).reshape(-1))
    traj = make_path(path, start_position=pos0, start_quat=quat0)
    model = kin.model
    base = np.asarray(model.body_pos[int(model.jnt_bodyid[kin.joint_ids[0]])], dtype=np.float64)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    floor_z = float(model.geom_pos[floor, 2]) if floor >= 0 else -math.inf
    qq = q
    for t in np.linspace(0.0, traj.duration, checks):
        s = traj.sample(float(t))
        if np.linalg.norm(s.position - base) > 0.98 * kin.reach or s.position[2] < floor_z + _FLOOR_CLEARANCE:
            return False
        nxt = project_to_pose(kin, qq, s.position, s.quat)
        if nxt is None:
            return False
        qq = nxt
    return True


def _path_points(kin: ArmKinematics, q: FloatArray, path: dict[str, Any], checks: int) -> FloatArray:
    pos0, R0 = kin.forward(q)
    quat0 = np.empty(4)
    mujoco.mju_mat2Quat(quat0, np.asarray(R0, dtype=np.float64).reshape(-1))
    traj = make_path(path, start_position=pos0.copy(), start_quat=quat0)
    return np.array([traj.sample(float(t)).position for t in np.linspace(0.0, traj.duration, checks)])


def draw_obstacles(sc: Scenario, q: FloatArray, path: dict[str, Any], rng: np.random.Generator, planar: bool,
                   *, checks: int = 48, attempts: int = 200) -> list[dict[str, Any]] | None:
    """The scenario's ``[[obstacles]]`` at random centres (module docstring) around the start
    configuration ``q`` and the variant's ``path``, or None when ``attempts`` draws all fail.
    The draws come from ``rng`` (reproducible)."""
    from ftcontrol.control.limits.obstacles import DEFAULT_MARGIN, ClearancePairs, clearance
    from ftcontrol.sim.obstacles import obstacle_limit, point_distance
    from ftcontrol.sim.physics import load_arm

    model, kin, _ = load_arm(sc)  # a private copy of the template's model: its obstacle geoms are moved
    pairs = ClearancePairs.for_arm(kin)
    geoms = sorted({int(g) for g in pairs.obstacle})
    margin = float((obstacle_limit(sc) or {}).get("margin", DEFAULT_MARGIN))
    data = mujoco.MjData(model)
    data.qpos[:] = model.key_qpos[0] if model.nkey else model.qpos0
    data.qpos[kin.qpos_ids] = q
    base = np.asarray(model.body_pos[int(model.jnt_bodyid[kin.joint_ids[0]])], dtype=np.float64)
    pts = _path_points(kin, np.asarray(q), path, checks)
    for _ in range(attempts):
        centres = []
        for ob in sc.obstacles:
            while True:
                x = _unit(rng, planar) * kin.reach * 0.95 * float(rng.uniform()) ** (0.5 if planar else 1.0 / 3.0)
                if planar:
                    x[2] = float(ob.position[2]) - base[2]
                if np.linalg.norm(x) >= 0.25 * kin.reach:
                    break
            centres.append(base + x)
        drawn = [ob.model_copy(update={"position": [float(v) for v in c]}) for ob, c in zip(sc.obstacles, centres)]
        if any(point_distance(ob, p) < margin + 0.05 for ob in drawn for p in pts):
            continue
        model.geom_pos[geoms] = np.asarray(centres)
        mujoco.mj_kinematics(model, data)
        if clearance(model, data, pairs) >= margin + 0.02:
            return [ob.model_dump(exclude_none=True) for ob in drawn]
    return None


def draw_task_variants(sc: Scenario, n: int, seed: int, *, checks: int = 24) -> list[TaskVariant]:
    """``n`` reachable variants of ``sc``'s task (module docstring), reproducible from ``seed``.

    Raises:
        InputError: an unsupported path type, or fewer than ``n`` reachable variants in
            ``50 n`` draws.
    """
    base = sc.path.model_dump()
    if base["type"] not in SUPPORTED:
        raise InputError(f"--tasks supports the path types {', '.join(SUPPORTED)}, not {base['type']!r}", field="--tasks")
    _, kin = scenario_kinematics(sc)
    planar = 2 not in kin.task.rows
    lo = np.where(np.isfinite(kin.range[:, 0]), kin.range[:, 0], -math.pi) + _MARGIN
    hi = np.where(np.isfinite(kin.range[:, 1]), kin.range[:, 1], math.pi) - _MARGIN
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7A5C]))
    out: list[TaskVariant] = []
    for _ in range(50 * n):
        if len(out) == n:
            break
        q_pose = rng.uniform(lo, hi)
        path, params = _draw_path(base, rng, planar)
        pos0, R0 = kin.forward(q_pose)
        quat0 = np.empty(4)
        mujoco.mju_mat2Quat(quat0, np.asarray(R0, dtype=np.float64).reshape(-1))
        q_start = project_to_pose(kin, rng.uniform(lo, hi), pos0.copy(), quat0)
        q = q_pose if q_start is None else q_start
        if not _reachable(kin, q, path, checks):
            continue
        params.update({"x0": float(pos0[0]), "y0": float(pos0[1]), "z0": float(pos0[2])})
        obstacles: tuple[dict[str, Any], ...] = ()
        if sc.obstacles:
            drawn = draw_obstacles(sc, q, path, rng, planar)
            if drawn is None:
                continue
            obstacles = tuple(drawn)
            for k, ob in enumerate(obstacles, start=1):
                params.update({f"o{k}_x": ob["position"][0], f"o{k}_y": ob["position"][1], f"o{k}_z": ob["position"][2]})
        out.append(TaskVariant(len(out), tuple(float(x) for x in q), path, params, obstacles))
    if len(out) < n:
        raise InputError(f"found only {len(out)} reachable task variants of {n} in {50 * n} draws", source=sc.source, field="--tasks")
    return out
