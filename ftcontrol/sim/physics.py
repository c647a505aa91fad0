"""The physics side of a simulation: the model compiled with one brake (a joint equality
constraint, off until a failure) per arm joint, the scheduled failures, the arm's
actuators and its joint speed limits (see :mod:`ftcontrol.sim.simulation`)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.core.model_loading import floating_joints, load_model, prepared_spec
from ftcontrol.errors import InputError, ModelError, ScenarioError
from ftcontrol.memo import LRUCache, file_stamp
from ftcontrol.sim.obstacles import ObstacleSpec, add_obstacles
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.servo import implicit_servo_damping

__all__ = [
    "Actuation",
    "actuators_for",
    "load_arm",
    "scenario_kinematics",
    "velocity_limits",
    "DEFAULT_VELOCITY_LIMIT",
    "LOCK_SOLREF_FACTOR",
    "MAX_REFERENCE_LEAD",
    "FailureSpec",
    "engage_brake",
    "release_actuator",
]

FloatArray = NDArray[np.float64]

LOCK_SOLREF_FACTOR = 2.0
"""The brake's constraint time constant is this many physics timesteps (MuJoCo's minimum)."""

DEFAULT_VELOCITY_LIMIT = 1.5
"""rad/s, for models without a ``velocity_limits`` custom numeric and no scenario value."""


MAX_REFERENCE_LEAD = 0.1
"""rad: anti-windup, the position reference never runs further than this ahead of the joint."""


@dataclass(frozen=True)
class FailureSpec:
    """A scheduled failure of joint ``index`` at ``time``, detected after ``detection_delay``:
    ``mode = "locked"`` brakes it at once; ``"free"`` releases its actuator, and on detection
    the brake engages where it is then (``brake_on_detection``) or it stays passive."""

    joint: str
    index: int
    time: float
    detection_delay: float = 0.0
    mode: str = "locked"
    brake_on_detection: bool = True

    @property
    def detected_time(self) -> float:
        """Time at which the controller learns of the failure."""
        return self.time + self.detection_delay


def _compile_with_brakes(model_path: Path, joint_names: Sequence[str], timestep: float, site: str | None = None,
                         fix_base: bool = False, obstacles: Sequence[ObstacleSpec] = ()) -> mujoco.MjModel:
    """The model file compiled for simulation: the frame site added if ``site`` names a body
    (:func:`~ftcontrol.core.model_loading.add_frame_site`), for a URDF its overlapping links
    excluded and position servos on its joints (it has no actuators), one brake per arm
    joint, and the scenario's obstacles (:func:`~ftcontrol.sim.obstacles.add_obstacles`)."""
    spec = prepared_spec(model_path, site=site, servos=True, fix_base=fix_base)
    add_obstacles(spec, obstacles)
    tc = LOCK_SOLREF_FACTOR * timestep
    for name in joint_names:
        spec.add_equality(
            name=f"ftcontrol_brake_{name}",
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=name,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            active=False,
            solref=[tc, 1.0],
            solimp=[0.999, 0.9999, 0.001, 0.5, 2.0],
        )
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"does not compile with brakes: {' '.join(str(exc).split())}", source=str(model_path)) from None


@dataclass
class Actuation:
    """How each arm joint is driven: actuator ids and kinds, servo feed-forward, motor gains."""

    kind: NDArray[np.int64]  # 0 position, 1 velocity, 2 motor
    act_ids: NDArray[np.int64]
    ff: NDArray[np.float64]  # kv / kp of position servos (velocity feed-forward, s)
    kp: float = 1000.0
    kd: float = 50.0
    moved_damping: dict[int, tuple[int, float]] = field(default_factory=dict)  # servo.implicit_servo_damping


def actuators_for(model: mujoco.MjModel, kin: ArmKinematics, source: str) -> Actuation:
    act_ids, kinds, ff = [], [], []
    for name, j in zip(kin.joint_names, kin.joint_ids):
        found = -1
        for a in range(model.nu):
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) and int(model.actuator_trnid[a, 0]) == int(j):
                found = a
                break
        if found < 0:
            raise ModelError(f"joint {name!r} has no actuator (each arm joint needs one)", source=source)
        b = model.actuator_biasprm[found]
        kinds.append(0 if b[1] < 0 else (1 if b[2] < 0 else 2))
        act_ids.append(found)
        ff.append(float(-b[2] / -b[1]) if b[1] < 0 else 0.0)
    moved = implicit_servo_damping(model)  # after reading the kinds and gains (it zeroes biasprm[2])
    return Actuation(np.asarray(kinds), np.asarray(act_ids), np.asarray(ff), moved_damping=moved)


def velocity_limits(model: mujoco.MjModel, kin: ArmKinematics, override: tuple[float, ...] | float | None, source: str) -> FloatArray:
    if override is not None:
        v = np.asarray(override, dtype=float)
        if v.ndim == 0:  # one value for every joint
            return np.full(kin.n, float(v))
        if v.shape != (kin.n,):
            raise ScenarioError(
                f"needs {kin.n} values (one per joint), got {v.size}", source=source, field="[controller].velocity_limits"
            )
        return v.copy()
    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "velocity_limits")
    if nid >= 0:
        adr, size = int(model.numeric_adr[nid]), int(model.numeric_size[nid])
        data = model.numeric_data[adr : adr + size]
        if size == kin.n:
            return np.asarray(data, dtype=float).copy()
    return np.full(kin.n, DEFAULT_VELOCITY_LIMIT)


def release_actuator(model: mujoco.MjModel, actuator: int, moved_damping: dict[int, tuple[int, float]] | None = None) -> None:
    """A free-swinging failure (English and Maciejewski 1998): the joint's actuator gives no
    torque from now on (gain and bias zeroed, so ``force = gain ctrl + bias = 0``, and the
    servo damping :func:`~ftcontrol.sim.servo.implicit_servo_damping` moved into the joint,
    ``moved_damping``, taken out again); the model's own joint damping, friction and
    armature stay. ``model`` must be the simulation's own copy."""
    model.actuator_gainprm[actuator, :] = 0.0
    model.actuator_biasprm[actuator, :] = 0.0
    if moved_damping and actuator in moved_damping:
        dof, damping = moved_damping.pop(actuator)
        model.dof_damping[dof] -= damping


def engage_brake(model: mujoco.MjModel, data: mujoco.MjData, brake: int, qpos_adr: int, dof: int) -> float:
    """Switch brake equality ``brake`` on at the joint's current angle (rad, returned) and
    zero its velocity: the joint holds there whatever drives it."""
    angle = float(data.qpos[qpos_adr])
    model.eq_data[brake, :] = 0.0
    model.eq_data[brake, 0] = angle
    data.eq_active[brake] = 1
    data.qvel[dof] = 0.0
    return angle


def scenario_kinematics(sc: Scenario) -> tuple[mujoco.MjModel, ArmKinematics]:
    """The scenario's model as written (no brakes) and its arm's kinematics; errors name the
    scenario file and the ``[model]`` field.

    Raises:
        ScenarioError: the model file does not exist (with how to get a Menagerie model).
        InputError: bad model, site, task or joints.
    """
    mpath = sc.model_path
    if not mpath.is_file():
        hint = ""
        if "menagerie" in str(mpath).lower():  # a third-party model that is not shipped: say how to get it
            hint = ("; get MuJoCo Menagerie with `git clone https://github.com/google-deepmind/mujoco_menagerie` "
                    "and point [model].path at its kuka_iiwa_14/scene.xml (relative to the scenario file)")
        what = "is a symbolic link loop" if mpath.is_symlink() else "does not exist"
        raise ScenarioError(f"model file {mpath} {what}{hint}", source=sc.source, field="[model].path")
    try:
        base_model = load_model(mpath, site=sc.model.site, fix_base=sc.model.fix_base)
        kin = ArmKinematics(base_model, sc.model.site, sc.model.task, sc.model.scale, sc.model.joints)
    except InputError as exc:
        raise type(exc)(exc.detail, source=sc.source, field=f"[model].{exc.field or 'path'}") from None
    _check_floating(sc, base_model, kin)
    return base_model, kin


def _check_floating(sc: Scenario, model: mujoco.MjModel, kin: ArmKinematics) -> None:
    """Refuse an arm that a free or ball joint moves (a floating base, a humanoid's root):
    nothing drives it, so the arm would fall or swing while the run looks whole."""
    floating = floating_joints(model, int(model.site_bodyid[kin.site_id]))
    if not floating:
        return
    name, kind, body = floating[0]
    if kind == "free":
        raise ScenarioError(f"the arm hangs from free joint {name!r} (body {body!r}), which nothing holds: it would fall; "
                            "set [model] fix_base = true to hold the base where the model puts it",
                            source=sc.source, field="[model].fix_base")
    raise ScenarioError(f"ball joint {name!r} (body {body!r}) moves site {kin.site_name!r}; ftcontrol drives hinge and "
                        "slide joints only (model it as three hinges)", source=sc.source, field="[model].path")


MAX_ARMS = 8
"""Compiled arms kept per process (least recently used dropped first)."""

_ARMS: LRUCache[tuple[object, ...], tuple[mujoco.MjModel, ArmKinematics]] = LRUCache(MAX_ARMS)
"""Per-process cache: a model file's arm compiled with brakes, and its kinematics (on that
model, which nothing changes: each simulation gets a copy)."""


def _arm_key(sc: Scenario) -> tuple[object, ...] | None:
    """What identifies a compiled arm: the model file (path, size, modification time) and
    the ``[model]`` table; None when the file cannot be read (the uncached path says why)."""
    try:
        stamp = file_stamp(sc.model_path)
    except OSError:
        return None
    m = sc.model
    task = m.task if isinstance(m.task, str) else tuple(m.task)  # a list of rows is not hashable
    obstacles = tuple(ob.model_dump_json() for ob in sc.obstacles)
    return (*stamp, m.site, task, m.scale, None if m.joints is None else tuple(m.joints), m.fix_base, obstacles)


def load_arm(sc: Scenario) -> tuple[mujoco.MjModel, ArmKinematics, NDArray[np.int64]]:
    """The model compiled with one brake per arm joint and the scenario's obstacles (a
    private copy: the simulation changes it), the arm's kinematics and the brake ids. The compiled model and the
    kinematics are cached per process, so that the cells of a campaign do not parse,
    compile and analyse the arm again: the kinematics are those of the cached model (the
    same constants as the copy; they never read what a simulation changes in its copy, an
    engaged brake's equality or a released actuator)."""
    def compile_arm() -> tuple[mujoco.MjModel, ArmKinematics]:
        base_model, kin0 = scenario_kinematics(sc)
        braked = _compile_with_brakes(sc.model_path, kin0.joint_names, float(base_model.opt.timestep), sc.model.site,
                                      sc.model.fix_base, sc.obstacles)
        return braked, ArmKinematics(braked, sc.model.site, sc.model.task, sc.model.scale, list(kin0.joint_names))

    key = _arm_key(sc)
    hit = compile_arm() if key is None else _ARMS.get_or_make(key, compile_arm)
    model = copy.copy(hit[0])
    kin = hit[1]
    brake_ids = np.asarray(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"ftcontrol_brake_{nm}") for nm in kin.joint_names]
    )
    return model, kin, brake_ids
