"""MuJoCo simulation of an arm under the fault-tolerant controller, with locked-joint failures.

The physics runs at the model's timestep; the controller at its own rate (the number of
physics steps per control step is ``round(1 / (rate * timestep))``, at least 1). Between
control steps the commanded velocity is integrated into a position reference ``q_ref``
that drives the model's actuators:

* position servos (``biasprm[1] < 0``, MuJoCo ``<position>`` or an equivalent
  ``<general>``, force ``kp (ctrl - q) - kv qdot``): ``ctrl = q_ref + (kv/kp) qdot_cmd``,
  the velocity feed-forward that cancels the servo's damping lag;
* velocity servos (``biasprm[2] < 0``, ``biasprm[1] = 0``): ``ctrl = qdot_cmd``;
* motors (no bias): ``ctrl = kp (q_ref - q) + kd (qdot_cmd - qdot)`` with the scenario's
  servo gains.

The robot's low-level controller compensates gravity and Coriolis forces on the arm's
joints (``qfrc_applied = qfrc_bias``), as real torque-controlled arms do.

A locked failure brakes the joint in the physics: a joint equality constraint
``q_i = q_lock`` (added to the model through ``MjSpec``, stiff ``solref``) is switched on
through ``data.eq_active`` at the failure time, whatever the actuator commands. The
controller learns of it ``detection_delay`` seconds later and until then commands the
joint as if it worked; from then on it excludes the joint and holds its reference at the
locked angle.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control.config import ControllerConfig
from ftcontrol.control import FaultTolerantController
from ftcontrol.control.strategies import check_strategy, make_strategy
from ftcontrol.errors import InputError, ModelError, ScenarioError
from ftcontrol.core.kinematics import ArmKinematics, load_model
from ftcontrol.core.measures import fault_tolerance
from ftcontrol.sim.trajectories import Path as TargetPath
from ftcontrol.sim.trace import FailureEvent, RunTrace
from ftcontrol.sim.scenario import Scenario

__all__ = ["FailureSpec", "Simulation", "build_simulation", "LOCK_SOLREF_FACTOR"]

FloatArray = NDArray[np.float64]

LOCK_SOLREF_FACTOR = 2.0
"""The brake's constraint time constant is this many physics timesteps (MuJoCo's minimum)."""

DEFAULT_VELOCITY_LIMIT = 1.5
"""rad/s, for models without a ``velocity_limits`` custom numeric and no scenario value."""


@dataclass(frozen=True)
class FailureSpec:
    """A scheduled failure: joint ``index`` locks at ``time``; detected after ``detection_delay``."""

    joint: str
    index: int
    time: float
    detection_delay: float = 0.0
    mode: str = "locked"

    @property
    def detected_time(self) -> float:
        """Time at which the controller learns of the failure."""
        return self.time + self.detection_delay


def _compile_with_brakes(model_path: Path, joint_names: Sequence[str], timestep: float) -> mujoco.MjModel:
    try:
        spec = mujoco.MjSpec.from_file(str(model_path))
    except Exception as exc:
        raise ModelError(f"does not compile: {' '.join(str(exc).split())}", source=str(model_path)) from None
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


MAX_REFERENCE_LEAD = 0.1
"""rad: anti-windup, the position reference never runs further than this ahead of the joint."""


@dataclass
class _Actuation:
    kind: NDArray[np.int64]  # 0 position, 1 velocity, 2 motor
    act_ids: NDArray[np.int64]
    ff: NDArray[np.float64]  # kv / kp of position servos (velocity feed-forward, s)
    kp: float = 1000.0
    kd: float = 50.0


def _actuators_for(model: mujoco.MjModel, kin: ArmKinematics, source: str) -> _Actuation:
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
    return _Actuation(np.asarray(kinds), np.asarray(act_ids), np.asarray(ff))


def _velocity_limits(model: mujoco.MjModel, kin: ArmKinematics, override: tuple[float, ...] | float | None, source: str) -> FloatArray:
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


@dataclass
class Simulation:
    """A ready-to-run simulation built from a scenario (see :func:`build_simulation`).

    Attributes:
        scenario: the validated scenario.
        model, data: MuJoCo model (with brake equalities) and data.
        kinematics: the arm's task kinematics.
        controller: the QP controller.
        path: the end-effector target path.
        failures: scheduled failures, in time order.
        q0: start configuration (rad).
        substeps: physics steps per control step.
    """

    scenario: Scenario
    model: mujoco.MjModel
    data: mujoco.MjData
    kinematics: ArmKinematics
    controller: FaultTolerantController
    path: TargetPath
    failures: list[FailureSpec]
    q0: FloatArray
    substeps: int
    actuation: _Actuation
    brake_ids: NDArray[np.int64]
    record: RunTrace = field(init=False)
    complete: bool = field(default=False, init=False)
    wall_time: float = field(default=0.0, init=False)

    @property
    def control_dt(self) -> float:
        """Actual control period: ``substeps * timestep`` (s)."""
        return self.substeps * float(self.model.opt.timestep)

    def run(self, progress: Callable[[float], None] | None = None) -> RunTrace:
        """Simulate until ``duration + settle``; a ``KeyboardInterrupt`` stops the run early
        and leaves :attr:`complete` False with the steps done so far in :attr:`record`.

        Args:
            progress: called with the simulated time after each control step.
        """
        m, d, kin, ctrl = self.model, self.data, self.kinematics, self.controller
        sc = self.scenario
        n = kin.n
        h = float(m.opt.timestep)
        n_ctrl = int(math.ceil(sc.end_time / self.control_dt - 1e-9))
        rec = RunTrace.allocate(kin.joint_names, n_ctrl)
        self.record = rec
        q_ref = self.q0.copy()
        act = self.actuation
        pos_act = act.act_ids[act.kind == 0]
        pos_j = np.flatnonzero(act.kind == 0)
        vel_act = act.act_ids[act.kind == 1]
        vel_j = np.flatnonzero(act.kind == 1)
        mot_act = act.act_ids[act.kind == 2]
        mot_j = np.flatnonzero(act.kind == 2)
        dofs, qpos_ids = kin.dof_ids, kin.qpos_ids
        lo, hi = kin.range[:, 0], kin.range[:, 1]
        pending_lock = list(self.failures)
        pending_detect = sorted(self.failures, key=lambda f: f.detected_time)
        locked = np.zeros(n, dtype=bool)
        events: dict[str, FailureEvent] = {}
        last_r = np.full(n, np.nan)
        last_w = float("nan")
        quat = np.empty(4)
        t0 = time.perf_counter()
        k = 0
        try:
            for k in range(n_ctrl):
                t = float(d.time)
                while pending_detect and pending_detect[0].detected_time <= t + 1e-9 and pending_detect[0].joint in events:
                    f = pending_detect.pop(0)
                    ctrl.mark_locked(f.index)
                    q_ref[f.index] = events[f.joint].locked_angle
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                tgt = self.path.sample(t)
                out = ctrl.step(d, tgt.position, tgt.quat, tgt.velocity, tgt.angular_velocity)
                q = d.qpos[qpos_ids]
                rec.t[k] = t
                rec.q[k] = q
                rec.qdot_cmd[k] = out.qdot
                rec.ee_pos[k] = d.site_xpos[kin.site_id]
                mujoco.mju_mat2Quat(quat, d.site_xmat[kin.site_id])
                rec.ee_quat[k] = quat
                rec.target_pos[k] = tgt.position
                rec.target_quat[k] = tgt.quat
                rec.pos_err[k] = out.pos_err
                rec.ori_err[k] = out.ori_err
                rec.r[k] = out.r
                rec.w[k] = out.measures.w
                rec.w_reduced[k] = out.r * out.measures.w
                rec.min_r[k] = out.min_r
                rec.working[k] = ctrl.working
                rec.locked[k] = locked
                rec.slack[k] = out.slack
                rec.at_limit[k] = bool(np.any((q - lo < 1e-3) | (hi - q < 1e-3)))
                rec.size = k + 1
                last_r, last_w = out.r, out.measures.w
                qdot = out.qdot
                ff = act.ff[pos_j] * qdot[pos_j]
                for _ in range(self.substeps):
                    q_ref += qdot * h
                    qm = d.qpos[qpos_ids]
                    np.clip(q_ref, qm - MAX_REFERENCE_LEAD, qm + MAX_REFERENCE_LEAD, out=q_ref)
                    np.clip(q_ref, lo, hi, out=q_ref)
                    if pos_act.size:
                        d.ctrl[pos_act] = q_ref[pos_j] + ff
                    if vel_act.size:
                        d.ctrl[vel_act] = qdot[vel_j]
                    if mot_act.size:
                        d.ctrl[mot_act] = act.kp * (q_ref[mot_j] - d.qpos[qpos_ids[mot_j]]) + act.kd * (
                            qdot[mot_j] - d.qvel[dofs[mot_j]]
                        )
                    d.qfrc_applied[dofs] = d.qfrc_bias[dofs]
                    while pending_lock and pending_lock[0].time <= float(d.time) + 1e-9:
                        f = pending_lock.pop(0)
                        angle = float(d.qpos[qpos_ids[f.index]])
                        eq = int(self.brake_ids[f.index])
                        m.eq_data[eq, :] = 0.0
                        m.eq_data[eq, 0] = angle
                        d.eq_active[eq] = 1
                        d.qvel[dofs[f.index]] = 0.0
                        locked[f.index] = True
                        events[f.joint] = FailureEvent(
                            f.joint, f.index, f.time, f.detected_time, angle, f.mode,
                            float(last_r[f.index]), float(last_r[f.index] * last_w),
                        )
                    mujoco.mj_step(m, d)
                if progress is not None:
                    progress(float(d.time))
            self.complete = True
        except KeyboardInterrupt:
            self.complete = False
        finally:
            self.wall_time = time.perf_counter() - t0
            rec.failures = sorted(events.values(), key=lambda e: e.time)
        return rec


def _resolve_initial_q(sc: Scenario, model: mujoco.MjModel, kin: ArmKinematics) -> FloatArray:
    init = sc.initial
    src = sc.source
    mode = init.resolved_mode
    base = mode if mode != "optimize" else (init.optimize_from or ("q" if init.q is not None else "keyframe"))
    if base == "q":
        assert init.q is not None
        if len(init.q) != kin.n:
            raise ScenarioError(
                f"needs {kin.n} joint values ({', '.join(kin.joint_names)}), got {len(init.q)}", source=src, field="[initial].q"
            )
        q = np.asarray(init.q, dtype=float)
    else:
        if model.nkey == 0:
            raise ScenarioError("the model has no keyframe; give q = [...]", source=src, field="[initial].mode")
        key = 0
        if init.key is not None:
            key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, init.key)
            if key < 0:
                names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, i) for i in range(model.nkey)]
                raise ScenarioError(f"unknown keyframe {init.key!r}; valid: {', '.join(n or '?' for n in names)}", source=src, field="[initial].key")
        q = model.key_qpos[key][kin.qpos_ids].copy()
    if init.noise > 0:
        rng = np.random.default_rng(sc.seed)
        q = q + rng.normal(0.0, init.noise, size=q.shape)
        q = np.clip(q, kin.range[:, 0] + 1e-3, kin.range[:, 1] - 1e-3)
    lo, hi = kin.range[:, 0], kin.range[:, 1]
    bad = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(
            f"unreachable start pose: joint {kin.joint_names[i]} = {q[i]:.4g} rad is outside its range "
            f"[{lo[i]:.4g}, {hi[i]:.4g}]",
            source=src,
            field="[initial]",
        )
    return q


def optimize_start(
    kin: ArmKinematics, config: ControllerConfig, velocity_limits: FloatArray, q: FloatArray, seconds: float
) -> FloatArray:
    """Self-motion before the path starts: integrate the controller kinematically
    (``q += qdot dt``) holding the start end-effector pose, for ``seconds`` or until the
    strategy's measure stops improving; returns the configuration reached."""
    strat = make_strategy(config.strategy)
    if not strat.uses_gradient:
        return q.copy()
    model = kin.model
    d = mujoco.MjData(model)
    d.qpos[:] = model.qpos0
    kin.set_q(d, q)
    pos0, R0 = kin.site_pose(d)
    quat0 = np.empty(4)
    mujoco.mju_mat2Quat(quat0, R0.reshape(-1))
    # kinematic pre-phase: no contact geometry needed
    ctrl = FaultTolerantController(kin, config.with_changes(floor_avoidance=False), velocity_limits)
    zero = np.zeros(3)
    qq = q.copy()
    weights = ctrl.weights
    best = strat.measure(fault_tolerance(kin.jacobian(d)), weights)
    stall = 0
    for _ in range(int(seconds / config.dt)):
        out = ctrl.step(d, pos0, quat0, zero, zero)
        qq = qq + out.qdot * config.dt
        kin.set_q(d, qq)
        val = strat.measure(out.measures, weights)
        stall = stall + 1 if val <= best + 1e-7 else 0
        best = max(best, val)
        if stall > 50:
            break
    return qq


def build_simulation(sc: Scenario, *, strategy: str | None = None) -> Simulation:
    """Validate everything that depends on the model and build the simulation.

    Raises:
        ModelError, JointError, ScenarioError: one-line errors naming file and field;
        nothing is written before this returns.
    """
    src = sc.source
    mpath = sc.model_path
    if not mpath.is_file():
        raise ScenarioError(f"model file {mpath} does not exist", source=src, field="[model].path")
    base_model = load_model(mpath)
    try:
        kin0 = ArmKinematics(base_model, sc.model.site, sc.model.task, sc.model.scale, sc.model.joints)
    except InputError as exc:
        raise type(exc)(exc.detail, source=src, field=f"[model].{exc.field or 'path'}") from None
    model = _compile_with_brakes(mpath, kin0.joint_names, float(base_model.opt.timestep))
    kin = ArmKinematics(model, sc.model.site, sc.model.task, sc.model.scale, list(kin0.joint_names))
    brake_ids = np.asarray(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"ftcontrol_brake_{nm}") for nm in kin.joint_names]
    )
    config = sc.controller if strategy is None else sc.controller.with_changes(strategy=strategy)
    if config.weights is not None and len(config.weights) != kin.n:
        raise ScenarioError(
            f"needs {kin.n} weights (one per joint: {', '.join(kin.joint_names)}), got {len(config.weights)}",
            source=src,
            field="[controller].weights",
        )
    vlim = _velocity_limits(model, kin, sc.controller.velocity_limits, src)
    actuation = _actuators_for(model, kin, str(mpath))

    failures: list[FailureSpec] = []
    for i, f in enumerate(sc.failures):
        fld = f"[[failures]] #{i + 1}"
        if f.joint not in kin.joint_names:
            raise ScenarioError(
                f"unknown joint {f.joint!r}; valid joints: {', '.join(kin.joint_names)}", source=src, field=f"{fld}.joint"
            )
        if not f.time < sc.end_time:
            raise ScenarioError(
                f"failure time {f.time} s is outside the run [0, {sc.end_time:g}) s", source=src, field=f"{fld}.time"
            )
        failures.append(FailureSpec(f.joint, kin.joint_names.index(f.joint), f.time, f.detection_delay, f.mode))
    names = [f.joint for f in failures]
    if len(set(names)) != len(names):
        raise ScenarioError(f"a joint fails twice: {names}", source=src, field="[[failures]]")
    failures.sort(key=lambda f: f.time)
    why = check_strategy(config.strategy, kin.n - kin.m)
    if why is not None:
        raise ScenarioError(why, source=src, field="[controller].strategy")

    q0 = _resolve_initial_q(sc, model, kin)
    if sc.initial.resolved_mode == "optimize":
        q0 = optimize_start(kin, config, vlim, q0, sc.initial.optimize_time)

    d = mujoco.MjData(model)
    d.qpos[:] = model.qpos0
    if model.nkey:
        d.qpos[:] = model.key_qpos[0]
    d.qpos[kin.qpos_ids] = q0
    d.qvel[:] = 0.0
    mujoco.mj_forward(model, d)
    pos0, R0 = kin.site_pose(d)
    quat0 = np.empty(4)
    mujoco.mju_mat2Quat(quat0, R0.reshape(-1))
    path = sc.path.build(pos0, quat0)
    _check_reachable(sc, kin, d, path)

    h = float(model.opt.timestep)
    substeps = max(1, int(round(1.0 / (config.rate * h))))
    ctrl = FaultTolerantController(kin, config, vlim)
    return Simulation(sc, model, d, kin, ctrl, path, failures, q0, substeps, actuation, brake_ids)


def _check_reachable(sc: Scenario, kin: ArmKinematics, d: mujoco.MjData, path: TargetPath) -> None:
    base = d.xanchor[kin.joint_ids[0]].copy()
    pts = path.positions(200)
    dist = np.linalg.norm(pts - base, axis=1)
    i = int(np.argmax(dist))
    if dist[i] > kin.reach * 0.999:
        raise ScenarioError(
            f"unreachable path: target point {np.round(pts[i], 3).tolist()} is {dist[i]:.3f} m from the base, "
            f"beyond the arm's reach {kin.reach:.3f} m",
            source=sc.source,
            field="[path]",
        )
