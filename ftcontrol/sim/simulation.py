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

The commanded velocity changes at each control step. Between two commands ``qdot_{k-1}``
and ``qdot_k`` the low-level controller ramps the velocity reference linearly over the
control period ``T`` (a first-order hold: ``qdot_ref(s) = qdot_{k-1} + a s``, ``a = (qdot_k -
qdot_{k-1}) / T``), integrates it into ``q_ref``, and feeds the inertial torque of that ramp
forward, ``M(q) a`` (MuJoCo's ``mj_mulM``, at the start of the period), besides
compensating gravity and Coriolis forces
on the arm's joints (``qfrc_applied = qfrc_bias + M a`` on the arm's dofs), as real
torque-controlled arms do. Without the hold a velocity step (self-motion starting, a worst
case switching) lags behind the servo by millimetres; with it the servo tracks the
reference to a fraction of a millimetre. The low-level controller does not know of a
failure before the controller does: until detection it ramps and feeds forward the
locked joint's command too, and the brake holds against it.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.control import ControlOutput, FaultTolerantController
from ftcontrol.control.config import ControllerConfig
from ftcontrol.control.step import orientation_error
from ftcontrol.control.limits import Limit, LimitContext, make_limit
from ftcontrol.control.strategies import check_strategy, strategy_setup
from ftcontrol.core import fast
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import InputError, ScenarioError
from ftcontrol.sim.divergence import Divergence, DivergenceWatch
from ftcontrol.sim.physics import (
    LOCK_SOLREF_FACTOR,
    MAX_REFERENCE_LEAD,
    FailureSpec,
    Actuation,
    actuators_for,
    load_arm,
    velocity_limits,
    engage_brake,
    release_actuator,
)
from ftcontrol.sim.ft_cache import cached_certificate
from ftcontrol.sim.ft_limits import FTCertificate
from ftcontrol.sim.clearance import Clearance
from ftcontrol.control.strategies.ftplan import PlannedNominal
from ftcontrol.planning.cache import cached_plan
from ftcontrol.planning.planner import FTPlan, SeedMotion
from ftcontrol.sim.model_error import ControllerModel, controller_model
from ftcontrol.sim.path_cache import PathMemo, memo_path
from ftcontrol.sim.run_state import RunCheckpoint, RunState, restore_checkpoint, take_checkpoint
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.servo import ServoBuffers, servo_substep, servo_substep_reference
from ftcontrol.sim.speed import track_max_speed
from ftcontrol.sim.estimate import RunEstimate, check_estimate, check_path_steps, estimate_run
from ftcontrol.sim.start import start_configuration
from ftcontrol.sim.trace import FailureEvent, RunTrace
from ftcontrol.sim.trajectories import Path as TargetPath
from ftcontrol.sim.trajectories import PathSample

__all__ = ["FailureSpec", "RunEstimate", "Simulation", "build_simulation", "check_estimate", "estimate_run",
           "seed_motions", "LOCK_SOLREF_FACTOR"]

FloatArray = NDArray[np.float64]

ChunkCallback = Callable[[RunTrace, int, int, list[FailureEvent]], None]
"""``on_chunk(record, start, stop, events)`` of :meth:`Simulation.run`."""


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
        certificate: with ``ft-limits``, the artificial joint limits certified before the
            path starts (:func:`ftcontrol.sim.ft_limits.certify_limits`).
        path_memo: ``path``'s per-process memo of samples (:mod:`ftcontrol.sim.path_cache`),
            or None to sample ``path`` itself.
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
    actuation: Actuation
    brake_ids: NDArray[np.int64]
    certificate: FTCertificate | None = None
    path_memo: PathMemo | None = None
    plan: FTPlan | None = None
    """With ``ft-plan``, the nominal motion planned before the path starts
    (:func:`ftcontrol.planning.planner.plan_motion`)."""
    controller_model: ControllerModel | None = None
    """With ``[model_error]``: the controller's wrong model (:mod:`ftcontrol.sim.model_error`)."""
    record: RunTrace = field(init=False)
    complete: bool = field(default=False, init=False)
    divergence: Divergence | None = field(default=None, init=False)
    """Set when MuJoCo found the physics unstable (:mod:`ftcontrol.sim.divergence`): the run
    ended there, not complete."""
    wall_time: float = field(default=0.0, init=False)
    servo_kernel: bool = field(default=fast.AVAILABLE, init=False)
    """Run the servo substeps with the compiled kernel (False: the numpy reference)."""
    max_joint_speed: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    """``(n,)`` rad/s: the largest ``|qvel_i|`` of each arm joint over the physics steps run
    (MuJoCo's ``qvel`` after each ``mj_step``)."""

    @property
    def control_dt(self) -> float:
        """Actual control period: ``substeps * timestep`` (s)."""
        return self.substeps * float(self.model.opt.timestep)

    @property
    def control_steps(self) -> int:
        """Control steps of the whole run: ``ceil((duration + settle) / control_dt)``."""
        return int(math.ceil(self.scenario.end_time / self.control_dt - 1e-9))

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        *,
        on_chunk: ChunkCallback | None = None,
        chunk_time: float | None = 1.0,
        chunk_wall: float | None = None,
        resume: RunCheckpoint | None = None,
        checkpoint_at: float | None = None,
        on_checkpoint: Callable[[RunCheckpoint], None] | None = None,
    ) -> RunTrace:
        """Simulate until ``duration + settle``; a ``KeyboardInterrupt`` stops the run early
        and leaves :attr:`complete` False with the steps done so far in :attr:`record`, and
        so does a divergence (MuJoCo's instability warnings, read after every control step),
        which sets :attr:`divergence`.

        Args:
            progress: called with the simulated time after each control step.
            on_chunk: called as ``on_chunk(record, start, stop, events)`` with the new rows
                ``[start, stop)`` and the failure events so far (streaming) whenever a chunk
                is due: after ``chunk_time`` seconds of simulated time or ``chunk_wall``
                seconds of wall-clock time since the last call, whichever comes first (None
                disables either). The rows after the last call (``record.size`` > last
                ``stop``) are the caller's to send.
            chunk_time: simulated seconds per chunk, or None.
            chunk_wall: wall-clock seconds per chunk, or None.
            resume: go on from this checkpoint (of a run of the same scenario, strategy
                and start, whose failures came later, if any) instead of from the start:
                the trace, the summary and the physics are those of a run from the start.
            checkpoint_at: a time (s): ``on_checkpoint`` receives the run's checkpoint at
                the start of the control step at or just before it, if no failure has
                engaged by then.

        Raises:
            ValueError: ``resume`` is of another run (start, joints, length), or one of
                this run's failures comes before it.
        """
        n_ctrl = self.control_steps
        chunk = n_ctrl + 1 if chunk_time is None else max(1, int(round(chunk_time / self.control_dt)))
        wall = math.inf if chunk_wall is None else chunk_wall
        clock = time.perf_counter
        sent = 0
        rec = RunTrace.allocate(self.kinematics.joint_names, n_ctrl, self.model.nq)
        self.record = rec
        st = self._start_state() if resume is None else self._resumed_state(resume, rec)
        self.max_joint_speed = st.speed
        wall0 = 0.0 if resume is None else resume.wall_time
        take = None if on_checkpoint is None else checkpoint_at
        watch, self.divergence = DivergenceWatch(self.data), None
        watch.start()
        t0 = last = clock()
        try:
            for k in range(rec.size, n_ctrl):
                t = float(self.data.time)
                if take is not None and t <= take < t + self.control_dt + 1e-9 and not st.events:
                    assert on_checkpoint is not None
                    on_checkpoint(self._checkpoint(st, rec, k, t, wall0 + clock() - t0))
                self._detect_failures(st, t)
                qdot = self._control_step(st, rec, k, t)
                self._physics_steps(st, qdot)
                if (dv := watch.check(t)) is not None:  # MuJoCo has reset the state: the run ends
                    self.divergence = dv
                    break
                if progress is not None:
                    progress(float(self.data.time))
                if on_chunk is not None and k + 1 < n_ctrl and (k + 1 - sent >= chunk or clock() - last >= wall):
                    self._derive_rows(rec, sent, k + 1)
                    on_chunk(rec, sent, k + 1, sorted(st.events.values(), key=lambda e: e.time))
                    sent = k + 1
                    last = clock()
            self.complete = self.divergence is None
        except KeyboardInterrupt:
            self.complete = False
        finally:
            watch.stop()
            self.wall_time = wall0 + time.perf_counter() - t0
            self._derive_rows(rec, sent, rec.size)
            rec.failures = sorted(st.events.values(), key=lambda e: e.time)
        return rec

    def _start_state(self) -> RunState:
        """The run state at the start: at rest in ``q0``, every failure pending."""
        n = self.kinematics.n
        return RunState(
            self.q0.copy(),
            list(self.failures),
            sorted(self.failures, key=lambda f: f.detected_time),
            np.zeros(n, dtype=bool),
            last_r=np.full(n, np.nan),
            powered=np.ones(n),
            servo=self._servo_buffers(),
            qacc=np.zeros(self.model.nv),
            tau=np.zeros(self.model.nv),
            speed=np.zeros(n),
        )

    def _servo_buffers(self) -> ServoBuffers:
        kin, act, cm = self.kinematics, self.actuation, self.controller_model
        buf = ServoBuffers.of(self.data, kin.qpos_ids, kin.dof_ids, kin.range, act.kind, act.act_ids, act.ff)
        return buf if cm is None else replace(buf, qfrc_bias=cm.dyn_data.qfrc_bias)  # the model's gravity compensation

    def _checkpoint(self, st: RunState, rec: RunTrace, k: int, t: float, wall_time: float) -> RunCheckpoint:
        """The run at the start of control step ``k`` (time ``t``), copied."""
        return take_checkpoint(st, self.data, rec, k, t, self.q0, self.controller.slack_solves, wall_time)

    def _resumed_state(self, cp: RunCheckpoint, rec: RunTrace) -> RunState:
        """The run state of checkpoint ``cp``, with this run's failures pending; MuJoCo's
        data, the trace's first rows and the slack count restored from it."""
        state = restore_checkpoint(cp, self.model, self.data, rec, self.q0, self.failures, self.control_steps)
        self.controller.slack_solves = cp.slack_solves
        return RunState(pending_lock=list(self.failures), pending_detect=sorted(self.failures, key=lambda f: f.detected_time),
                        servo=self._servo_buffers(), **state)

    def _detect_failures(self, st: RunState, t: float) -> None:
        """Tell the controller of the failures whose detection time has come."""
        pending = st.pending_detect
        while pending and pending[0].detected_time <= t + 1e-9 and pending[0].joint in st.events:
            f = pending.pop(0)
            ev = st.events[f.joint]
            if f.mode == "free" and f.brake_on_detection:
                kin = self.kinematics
                angle = engage_brake(self.model, self.data, int(self.brake_ids[f.index]), int(kin.qpos_ids[f.index]), int(kin.dof_ids[f.index]))
                st.events[f.joint] = ev = replace(ev, locked_angle=angle, guaranteed=self._guaranteed(st, f.index, angle))
            self.controller.mark_locked(f.index)
            st.q_ref[f.index] = ev.locked_angle if math.isfinite(ev.locked_angle) else st.q_ref[f.index]

    def _guaranteed(self, st: RunState, index: int, angle: float) -> bool | None:
        """Whether a lock of ``index`` at ``angle`` is certified (the first failure only: no
        other joint has failed before, or at the same instant)."""
        if self.certificate is None:
            return None
        first = all(e.index == index for e in st.events.values())
        return first and self.certificate.contains(index, angle)

    def _control_step(self, st: RunState, rec: RunTrace, k: int, t: float) -> FloatArray:
        """One controller step at time ``t``, recorded in row ``k``; returns the commanded qdot."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        tgt = self.path.sample(t) if self.path_memo is None else self.path_memo.sample(t)
        cm = self.controller_model
        if cm is None:
            out = self.controller.step(d, tgt.position, tgt.quat, tgt.velocity, tgt.angular_velocity)
        else:  # the controller sees its own model at the measured joint angles
            cd = cm.kinematic_data(d)
            pos, quat = cm.controller_target(d, tgt.position, tgt.quat)
            out = self.controller.step(cd, pos, quat, tgt.velocity, tgt.angular_velocity)
            out = out._replace(pos_err=float(np.linalg.norm(tgt.position - d.site_xpos[self.kinematics.site_id])),
                               ori_err=_true_ori_err(self.kinematics, d, tgt.quat))
        self._record(rec, k, t, tgt, out, st.locked)
        st.last_r, st.last_w = out.r, out.measures.w
        return out.qdot

    def _record(
        self, rec: RunTrace, k: int, t: float, tgt: PathSample, out: ControlOutput, locked: NDArray[np.bool_]
    ) -> None:
        """Row ``k`` of the trace; the columns derived from others (``w_reduced``,
        ``at_limit``) are filled in bulk by :meth:`_derive_rows`."""
        kin, d = self.kinematics, self.data
        rec.t[k] = t
        rec.q[k] = d.qpos[kin.qpos_ids]
        rec.qpos[k] = d.qpos
        rec.qdot_cmd[k] = out.qdot
        rec.ee_pos[k] = d.site_xpos[kin.site_id]
        mujoco.mju_mat2Quat(rec.ee_quat[k], d.site_xmat[kin.site_id])
        rec.target_pos[k] = tgt.position
        rec.target_quat[k] = tgt.quat
        rec.pos_err[k] = out.pos_err
        rec.ori_err[k] = out.ori_err
        rec.r[k] = out.r
        rec.w[k] = out.measures.w
        rec.min_r[k] = out.min_r
        rec.working[k] = self.controller.working
        rec.locked[k] = locked
        rec.slack[k] = out.slack
        rec.size = k + 1

    def _derive_rows(self, rec: RunTrace, start: int, stop: int) -> None:
        """Rows ``[start, stop)`` of the derived columns: ``w_reduced = r w`` and ``at_limit``
        (some joint within 1e-3 rad of a position limit)."""
        lo, hi = self.kinematics.range[:, 0], self.kinematics.range[:, 1]
        q = rec.q[start:stop]
        rec.w_reduced[start:stop] = rec.r[start:stop] * rec.w[start:stop, None]
        rec.at_limit[start:stop] = np.any((q - lo < 1e-3) | (hi - q < 1e-3), axis=1)

    def _physics_steps(self, st: RunState, qdot: FloatArray) -> None:
        """The physics steps of one control period: ramp the velocity reference from the last
        command to ``qdot`` and integrate it into the position reference, drive the actuators,
        feed the ramp's inertial torque forward (``M a``, at the period's start) and compensate
        gravity (:mod:`ftcontrol.sim.servo`), engage due brakes, step."""
        m, d, act = self.model, self.data, self.actuation
        h = float(m.opt.timestep)
        dofs = self.kinematics.dof_ids
        prev = st.qdot_prev if st.qdot_prev.size else np.zeros_like(qdot)
        accel = (qdot - prev) / (self.substeps * h)
        qacc, tau = st.qacc, st.tau
        qacc[dofs] = accel
        cm = self.controller_model
        if cm is None:
            mujoco.mj_mulM(m, d, tau, qacc)
        else:  # the servo's feed-forward with the controller's model, at each substep's state
            cm.refresh_dynamics(d)
            mujoco.mj_mulM(cm.model, cm.dyn_data, tau, qacc)
        tau_arm = tau[dofs]
        substep = servo_substep if self.servo_kernel else servo_substep_reference
        buf, q_ref, powered, kp, kd = st.servo, st.q_ref, st.powered, act.kp, act.kd
        assert buf is not None
        for s in range(self.substeps):
            if cm is not None and s:
                cm.refresh_dynamics(d)
            substep(buf, s, h, prev, accel, q_ref, MAX_REFERENCE_LEAD, kp, kd, tau_arm, powered)
            if st.pending_lock and st.pending_lock[0].time <= float(d.time) + 1e-9:
                self._engage_brakes(st)
            mujoco.mj_step(m, d)
            track_max_speed(d.qvel, dofs, st.speed)
        st.qdot_prev = qdot.copy()

    def _engage_brakes(self, st: RunState) -> None:
        """Lock the joints whose failure time has come (brake equality on, velocity zeroed)."""
        m, d, kin = self.model, self.data, self.kinematics
        while st.pending_lock and st.pending_lock[0].time <= float(d.time) + 1e-9:
            f = st.pending_lock.pop(0)
            angle = float(d.qpos[kin.qpos_ids[f.index]])
            if f.mode == "free":  # no torque from now on; braked (or not) on detection
                release_actuator(m, int(self.actuation.act_ids[f.index]), self.actuation.moved_damping)
                st.powered[f.index] = 0.0
                locked = math.nan
            else:
                locked = engage_brake(m, d, int(self.brake_ids[f.index]), int(kin.qpos_ids[f.index]), int(kin.dof_ids[f.index]))
            st.locked[f.index] = True
            r_i = float(st.last_r[f.index])
            ev = FailureEvent(f.joint, f.index, f.time, f.detected_time, locked, f.mode, r_i,
                              float(st.last_r[f.index] * st.last_w), angle)
            st.events[f.joint] = replace(ev, guaranteed=None if f.mode == "free" else self._guaranteed(st, f.index, locked))


# --------------------------------------------------------------------------------------
# Building a simulation
# --------------------------------------------------------------------------------------


def _check_config(sc: Scenario, config: ControllerConfig, kin: ArmKinematics) -> None:
    if config.weights is not None and len(config.weights) != kin.n:
        raise ScenarioError(
            f"needs {kin.n} weights (one per joint: {', '.join(kin.joint_names)}), got {len(config.weights)}",
            source=sc.source,
            field="[controller].weights",
        )


def _failures(sc: Scenario, kin: ArmKinematics) -> list[FailureSpec]:
    """The scenario's failures resolved against the arm, in time order."""
    src = sc.source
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
        failures.append(FailureSpec(f.joint, kin.joint_names.index(f.joint), f.time, f.detection_delay, f.mode, f.brake_on_detection))
    names = [f.joint for f in failures]
    if len(set(names)) != len(names):
        raise ScenarioError(f"a joint fails twice: {names}", source=src, field="[[failures]]")
    if names and len(set(names)) == kin.n:
        raise ScenarioError(
            f"locks every arm joint ({', '.join(names)}): nothing is left to move the end effector; "
            "at least one joint must keep working", source=src, field="[[failures]]",
        )
    failures.sort(key=lambda f: f.time)
    return failures


def _start_data(model: mujoco.MjModel, kin: ArmKinematics, q0: FloatArray) -> mujoco.MjData:
    """MuJoCo data at rest in ``q0`` (the other joints at the first keyframe), forward-computed."""
    d = mujoco.MjData(model)
    d.qpos[:] = model.qpos0
    if model.nkey:
        d.qpos[:] = model.key_qpos[0]
    d.qpos[kin.qpos_ids] = q0
    d.qvel[:] = 0.0
    mujoco.mj_forward(model, d)
    return d


def _start_path(sc: Scenario, kin: ArmKinematics, d: mujoco.MjData) -> PathMemo:
    """The target path from the end effector's start pose (memoised), checked to be within reach."""
    pos0, R0 = kin.site_pose(d)
    quat0 = np.empty(4)
    mujoco.mju_mat2Quat(quat0, R0.reshape(-1))
    memo = memo_path(sc.path, pos0, quat0)
    _check_reachable(sc, kin, d, memo)
    return memo


def _limits(sc: Scenario, ctx: LimitContext, extra: Sequence[Limit | Mapping[str, Any]]) -> list[Limit]:
    """The scenario's ``[[limits]]`` and the ``extra`` ones (declarations or limits), built."""
    out: list[Limit] = []
    decls = [(f"[[limits]] #{i + 1}", d.declaration()) for i, d in enumerate(sc.limits)]
    if sc.obstacles and not any(d.type == "obstacles" for d in sc.limits):  # the obstacles are always kept clear
        decls.append(("[[obstacles]]", {"type": "obstacles"}))
    decls += [(f"limits[{i}]", d) for i, d in enumerate(extra)]  # type: ignore[misc]
    for where, d in decls:
        if not isinstance(d, Mapping):
            out.append(d)
            continue
        try:
            out.append(make_limit(d, ctx))
        except InputError as exc:
            raise ScenarioError(exc.detail, source=sc.source, field=f"{where}.{exc.field or 'type'}") from None
    return out


def build_simulation(sc: Scenario, *, strategy: str | None = None, limits: Sequence[Limit | Mapping[str, Any]] = ()) -> Simulation:
    """Validate everything that depends on the model and build the simulation.

    Args:
        sc: the scenario.
        strategy: overrides ``[controller].strategy``.
        limits: more limits for the controller, besides the scenario's ``[[limits]]``: limit
            objects, or declarations such as ``{"type": "joint-velocity", "max": 0.05}``
            (:func:`~ftcontrol.control.limits.make_limit`).

    Raises:
        ModelError, JointError, ScenarioError: one-line errors naming file and field;
        nothing is written before this returns.
    """
    model, kin, brake_ids = load_arm(sc)
    config = sc.controller if strategy is None else sc.controller.with_changes(strategy=strategy)
    _check_config(sc, config, kin)
    vlim = velocity_limits(model, kin, sc.controller.velocity_limits, sc.source)
    actuation = actuators_for(model, kin, str(sc.model_path))
    failures = _failures(sc, kin)
    why = check_strategy(config.strategy, kin.n - kin.m)
    if why is not None:
        raise ScenarioError(why, source=sc.source, field="[controller].strategy")
    substeps = max(1, int(round(1.0 / (config.rate * float(model.opt.timestep)))))
    check_estimate(sc, estimate_run(sc.end_time, substeps * float(model.opt.timestep), substeps, kin.n))
    check_path_steps(sc, substeps * float(model.opt.timestep))  # both before the (costly) start search

    setup = strategy_setup(config)
    q0 = start_configuration(sc, model, kin, config, vlim)
    d = _start_data(model, kin, q0)
    memo = _start_path(sc, kin, d)

    certified: list[FTCertificate] = []

    def certified_ranges() -> FloatArray:
        if not certified:
            certified.append(cached_certificate(sc, kin, memo.path, q0))
        return np.asarray(certified[0].ranges, dtype=np.float64)

    cm = controller_model(model, kin, sc.model_error)
    ckin = kin if cm is None else cm.kinematics  # the controller's arm: its own model's
    _check_clear(sc, kin, q0)
    ctx = LimitContext(ckin, vlim, config.limit_gain, certified_ranges)
    ctrl_limits = [make(ctx) for make in setup.limits] + _limits(sc, ctx, limits)
    ctrl = FaultTolerantController(ckin, config, vlim, limits=ctrl_limits, objectives=[setup.objective])
    cert = certified[0] if certified else None
    plan = None
    if isinstance(setup.objective, PlannedNominal):
        plan = cached_plan(sc, ckin, memo.path, q0, ctrl.velocity_limits, seed_runner=seed_motions)
        setup.objective.bind(plan.at)
    return Simulation(sc, model, d, kin, ctrl, memo.path, failures, q0, substeps, actuation, brake_ids, cert, memo, plan=plan, controller_model=cm)


def _check_clear(sc: Scenario, kin: ArmKinematics, q0: FloatArray) -> None:
    """Refuse a start configuration that overlaps an obstacle (the run would start in collision)."""
    if not sc.obstacles:
        return
    d = Clearance(kin)(q0)
    if d < 0:
        raise ScenarioError(f"the start configuration {np.round(q0, 3).tolist()} overlaps an obstacle "
                            f"(clearance {d:.3f} m); move the obstacle or the start", source=sc.source, field="[[obstacles]]")


def _true_ori_err(kin: ArmKinematics, d: mujoco.MjData, target_quat: FloatArray) -> float:
    """The true orientation error angle (rad; NaN for a task without orientation)."""
    if not kin.task.has_orientation:
        return float("nan")
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, d.site_xmat[kin.site_id])
    e = orientation_error(target_quat, quat)
    return float(math.sqrt(e @ e))


def _check_reachable(sc: Scenario, kin: ArmKinematics, d: mujoco.MjData, path: TargetPath | PathMemo) -> None:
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


def seed_motions(sc: Scenario, q0: NDArray[np.float64], strategies: Sequence[str]) -> dict[str, SeedMotion]:
    """The planner's seed lanes (:class:`~ftcontrol.planning.planner.SeedMotion`): each of
    ``strategies``' runs of ``sc`` without failures from ``q0`` (rad), as
    :class:`~ftcontrol.planning.planner.SeedMotion` records (the control steps' times and
    measured joint angles). A seed is the strategy's MuJoCo run of the scenario without its
    ``[[failures]]`` (the motion the risk map judges), started from the plan's start ``q0``
    (``[initial] mode = "q"``); the planner samples it at its layer instants and projects it
    onto the path, so the plan survives at least as many locks as each linked seed
    (:func:`~ftcontrol.planning.planner.plan_motion`). Passed to
    :func:`~ftcontrol.planning.cache.cached_plan` as its ``seed_runner``.

    Raises:
        ScenarioError, InputError: a strategy that does not apply to the arm (its own one-line error).
    """
    free = sc.with_overrides(failures=[], initial={"mode": "q", "q": [float(x) for x in np.asarray(q0)]})
    out: dict[str, SeedMotion] = {}
    for name in strategies:
        rec = build_simulation(free, strategy=name).run()
        n = rec.size
        out[name] = SeedMotion(np.asarray(rec.t[:n], dtype=np.float64).copy(), np.asarray(rec.q[:n], dtype=np.float64).copy())
    return out
